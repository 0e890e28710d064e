"""The TD3 environment's observation (Eq. 25) and reward (Eq. 30) against a hand
computation on a state whose two legs differ, so that a leg sum, a wrong leg or a
missing unit conversion fails."""

import math

import numpy as np

from sts_repro.rl.env import (
    OBSERVATION_NAMES,
    REWARD_TERMS,
    agent_observation,
    agent_reward,
    reward_terms,
    tracking_signals,
)
from sts_repro.rl.env import _reward_from as reward_from

DEG = math.pi / 180.0


def task_observation():
    """Legs (right, left) x joints (hip, knee, ankle), in the task's units (rad, rad/s,
    Nm). Errors in degrees: hip +1 / -3, knee +2 / +4, ankle 0 / -1; error rates in
    deg/s: hip +10 / 0, knee -2 / +6, ankle +1 / +1."""
    q_ref = np.array([0.5, 1.0, 0.2])
    e1_deg = np.array([[1.0, 2.0, 0.0], [-3.0, 4.0, -1.0]])
    de1_deg = np.array([[10.0, -2.0, 1.0], [0.0, 6.0, 1.0]])
    qd_ref = np.array([-0.3, 0.4, 0.05])
    return {
        "joint_angles": q_ref + e1_deg * DEG,
        "joint_velocities": qd_ref + de1_deg * DEG,
        "reference_angles": q_ref,
        "reference_velocities": qd_ref,
        "torque": np.array([[10.0, -20.0, 5.0], [30.0, 40.0, -5.0]]),
        "phase_fraction": np.array([0.375]),
    }


K1 = np.array([2.0, 0.5, 4.0])
# e2 = de1 + k1 e1 by hand (deg/s): hip 10 + 2 = 12, 0 - 6 = -6; knee -2 + 1 = -1,
# 6 + 2 = 8; ankle 1 + 0 = 1, 1 - 4 = -3.
E2 = np.array([[12.0, -1.0, 1.0], [-6.0, 8.0, -3.0]])


def test_tracking_signals_by_hand():
    s = tracking_signals(task_observation(), K1)
    np.testing.assert_allclose(s["e1_deg"], [[1.0, 2.0, 0.0], [-3.0, 4.0, -1.0]], atol=1e-12)
    np.testing.assert_allclose(s["de1_deg_s"], [[10.0, -2.0, 1.0], [0.0, 6.0, 1.0]], atol=1e-12)
    np.testing.assert_allclose(s["e2_deg_s"], E2, atol=1e-12)
    q_ref_deg = np.array([0.5, 1.0, 0.2]) / DEG
    np.testing.assert_allclose(s["q_d_deg"], q_ref_deg, rtol=1e-12)
    np.testing.assert_allclose(s["q_deg"], q_ref_deg + s["e1_deg"], rtol=1e-12)
    np.testing.assert_array_equal(s["tau_nm"], task_observation()["torque"])
    assert s["rho"] == 0.375 and isinstance(s["rho"], float)


def test_observation_by_hand():
    scale = np.array([2.0, 10.0, 90.0, 45.0, 100.0, 0.5])
    assert len(scale) == len(OBSERVATION_NAMES)
    s = agent_observation(task_observation(), K1, scale)
    assert s.shape == (3, 6) and s.dtype == np.float32
    q_ref_deg = np.array([0.5, 1.0, 0.2]) / DEG
    # Leg means: e1 (-1, 3, -0.5) deg; e2 (3, 3.5, -1) deg/s; q = q_d + e1; tau (20, 10, 0).
    expected = np.column_stack(
        [
            np.array([-1.0, 3.0, -0.5]) / 2.0,
            np.array([3.0, 3.5, -1.0]) / 10.0,
            (q_ref_deg + [-1.0, 3.0, -0.5]) / 90.0,
            q_ref_deg / 45.0,
            np.array([20.0, 10.0, 0.0]) / 100.0,
            np.full(3, 0.375 / 0.5),
        ]
    )
    np.testing.assert_allclose(s, expected, rtol=1e-6, atol=1e-7)
    # Into a given buffer, the same numbers.
    out = np.zeros((3, 6), dtype=np.float32)
    assert agent_observation(task_observation(), K1, scale, out=out) is out
    np.testing.assert_array_equal(out, s)


def test_reward_by_hand():
    w_p, w_v, w_tau = 1.0, 0.1, 0.01
    # Leg means of the squares: e1^2 (5, 10, 0.5), e2^2 (90, 32.5, 5), tau^2 (500, 1000, 25).
    expected = -np.array(
        [
            1.0 * 5.0 + 0.1 * 90.0 + 0.01 * 500.0,
            1.0 * 10.0 + 0.1 * 32.5 + 0.01 * 1000.0,
            1.0 * 0.5 + 0.1 * 5.0 + 0.01 * 25.0,
        ]
    )
    reward = agent_reward(task_observation(), K1, w_p, w_v, w_tau)
    np.testing.assert_allclose(reward, expected, rtol=1e-12)
    np.testing.assert_allclose(reward, [-19.0, -23.25, -1.25], rtol=1e-12)
    # Each weight acts on its own term only.
    np.testing.assert_allclose(agent_reward(task_observation(), K1, 2.0, 0.0, 0.0), [-10, -20, -1])
    np.testing.assert_allclose(
        agent_reward(task_observation(), K1, 0.0, 1.0, 0.0), [-90, -32.5, -5]
    )
    np.testing.assert_allclose(
        agent_reward(task_observation(), K1, 0.0, 0.0, 1.0), [-500, -1000, -25]
    )


def test_reward_with_the_nominal_k1_and_per_joint_weights():
    s = tracking_signals(task_observation(), K1)
    nominal = np.array([1.0, 1.0, 1.0])
    # e2 with k1 = 1: hip 11, -3; knee 0, 10; ankle 1, 0 -> leg means of squares
    # (65, 50, 0.5).
    reward = reward_from(s, 0.0, 1.0, 0.0, nominal)
    np.testing.assert_allclose(reward, [-65.0, -50.0, -0.5], rtol=1e-12)
    weights = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(
        reward_from(s, weights, 0.0, 0.0), -weights * np.array([5.0, 10.0, 0.5]), rtol=1e-12
    )
    np.testing.assert_allclose(
        reward_from(s, 0.0, 0.0, weights), -weights * np.array([500.0, 1000.0, 25.0]), rtol=1e-12
    )


def test_reward_terms_by_hand():
    s = tracking_signals(task_observation(), K1)
    terms = reward_terms(s)
    assert terms.shape == (len(REWARD_TERMS), 3)
    np.testing.assert_allclose(terms[0], [5.0, 10.0, 0.5], rtol=1e-12)
    np.testing.assert_allclose(terms[1], [90.0, 32.5, 5.0], rtol=1e-12)
    np.testing.assert_allclose(terms[2], [500.0, 1000.0, 25.0], rtol=1e-12)
    nominal = reward_terms(s, np.array([1.0, 1.0, 1.0]))
    np.testing.assert_allclose(nominal[1], [65.0, 50.0, 0.5], rtol=1e-12)
    np.testing.assert_array_equal(nominal[[0, 2]], terms[[0, 2]])
    # The reward is minus the weighted sum of its terms.
    w = (0.3, 0.02, 0.004)
    np.testing.assert_allclose(
        agent_reward(task_observation(), K1, *w), -(np.array(w) @ terms), rtol=1e-12
    )
