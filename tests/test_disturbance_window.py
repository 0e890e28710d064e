"""The disturbance window, case by case on a short episode: the torque is on from the
tick at ``start_s`` to the tick before ``start_s + duration_s``, on the named joint of the
named legs only, and zero otherwise; bad windows are refused by name
(tests/test_properties.py draws windows at random)."""

import mujoco
import numpy as np
import pytest

from sts_repro.joints import JOINTS, SIDES
from sts_repro.task import ClosedLoop, Disturbance, SitToStandPhysics

from .conftest import JointPD, constant_reference

DT_S = 0.001
TICKS = 20


@pytest.fixture(scope="module")
def held_plant(plant_cfg):
    physics = SitToStandPhysics.from_config(plant_cfg, plant_cfg.postures_deg.seated)
    physics.reset_to_keyframe("seated")
    seated, trunk = physics.seated_posture()
    reference = constant_reference(seated, duration_s=TICKS * DT_S, dt_s=DT_S, trunk_rad=trunk)
    return physics, reference


def applied_per_tick(held_plant, disturbance, chunks=(TICKS,)):
    """``qfrc_applied`` after each tick (the force of the tick that just ran)."""
    physics, reference = held_plant
    physics.reset_to_keyframe("seated")
    physics.data.qfrc_applied[:] = 0.0
    bad_qacc = physics.data.warning[mujoco.mjtWarning.mjWARN_BADQACC]
    bad_ctrl = physics.data.warning[mujoco.mjtWarning.mjWARN_BADCTRL]
    resets, zeroed = bad_qacc.number, bad_ctrl.number
    loop = ClosedLoop(physics, JointPD(), reference, disturbance, record=False)
    rows = []
    for chunk in chunks:
        for _ in range(chunk):
            loop.run(1)
            rows.append(physics.data.qfrc_applied.copy())
    # A NaN torque makes MuJoCo zero the controls, a NaN force reset the state (and the
    # applied force): neither here.
    assert loop.done and bad_qacc.number == resets and bad_ctrl.number == zeroed
    return physics, np.array(rows)


def expected(physics, joint, sides, magnitude, on, off):
    rows = np.zeros((TICKS, physics.model.nv))
    for side in sides:
        rows[on:off, physics.dof_index[SIDES.index(side), JOINTS.index(joint)]] = magnitude
    return rows


@pytest.mark.parametrize(
    "joint, sides, magnitude, on, off",
    [
        ("knee", ("right",), 3.0, 5, 12),
        ("hip", ("left",), -2.5, 0, 1),
        ("ankle", SIDES, 7.0, 13, 20),
        ("hip", SIDES, 1.0, 0, 20),
    ],
)
def test_the_torque_is_on_over_the_window_on_the_named_legs(
    held_plant, joint, sides, magnitude, on, off
):
    disturbance = Disturbance(joint, magnitude, on * DT_S, (off - on) * DT_S, sides)
    physics, rows = applied_per_tick(held_plant, disturbance)
    np.testing.assert_array_equal(rows, expected(physics, joint, sides, magnitude, on, off))


def test_the_window_does_not_depend_on_how_the_run_is_split(held_plant):
    disturbance = Disturbance("knee", 4.0, 6 * DT_S, 5 * DT_S, ("left",))
    physics, rows = applied_per_tick(held_plant, disturbance, chunks=(3, 4, 13))
    np.testing.assert_array_equal(rows, expected(physics, "knee", ("left",), 4.0, 6, 11))


def test_no_disturbance_applies_nothing(held_plant):
    _, rows = applied_per_tick(held_plant, None)
    assert not rows.any()


def test_the_defaults_are_both_legs_from_5_s_for_1_s():
    disturbance = Disturbance("hip", 12.0)
    assert (disturbance.start_s, disturbance.duration_s, disturbance.sides) == (5.0, 1.0, SIDES)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"joint": "elbow"}, "disturbance.joint: unknown joint 'elbow'; expected one of hip, knee"),
        ({"sides": ("middle",)}, "disturbance.sides: unknown side 'middle'; expected right, left"),
        ({"start_s": -0.001}, "disturbance.start_s=-0.001 must be >= 0"),
        ({"start_s": float("nan")}, "disturbance.start_s=nan must be >= 0"),
        ({"duration_s": 0.0}, "disturbance.duration_s=0.0 must be > 0"),
        ({"duration_s": -1.0}, "disturbance.duration_s=-1.0 must be > 0"),
        ({"magnitude_nm": float("inf")}, "disturbance.magnitude_nm=inf must be finite"),
        ({"magnitude_nm": float("nan")}, "disturbance.magnitude_nm=nan must be finite"),
    ],
)
def test_a_bad_disturbance_is_refused_by_name(kwargs, message):
    values = {"joint": "knee", "magnitude_nm": 1.0, "start_s": 0.5, "duration_s": 0.5}
    with pytest.raises(ValueError) as err:
        Disturbance(**{**values, **kwargs})
    assert str(err.value).startswith(message)


def test_the_edges_of_a_valid_disturbance_are_accepted():
    assert Disturbance("knee", 0.0, start_s=0.0, duration_s=1e-9).start_s == 0.0
    Disturbance("ankle", -12.0, sides=("left",))


def test_a_window_must_end_within_the_episode():
    Disturbance("knee", 1.0, start_s=9.0, duration_s=1.0).check_within(10.0)
    # At the edge of the 1e-9 s slack (the sums are equal in floating point): accepted.
    Disturbance("knee", 1.0, start_s=9.0, duration_s=1.0 + 1e-9).check_within(10.0)
    with pytest.raises(ValueError) as err:
        Disturbance("knee", 1.0, start_s=9.5, duration_s=1.0).check_within(10.0)
    assert str(err.value) == (
        "disturbance window [9.5, 10.5] s (disturbance.start_s + duration_s) lies outside "
        "the 10.0 s episode"
    )
    with pytest.raises(ValueError, match="lies outside"):
        Disturbance("knee", 1.0, start_s=9.0, duration_s=1.0 + 1e-8).check_within(10.0)


def test_a_closed_loop_refuses_a_window_outside_its_episode(held_plant):
    physics, reference = held_plant
    with pytest.raises(ValueError, match="lies outside the 0.02 s episode"):
        ClosedLoop(physics, JointPD(), reference, Disturbance("hip", 1.0, 0.015, 0.01))
