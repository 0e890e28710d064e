"""Each formula of the report against a hand computation: the stiffness Table 10 implies
and ours, the torque floor of a moving reference, the estimator's diagnostics."""

import math

import mujoco
import numpy as np
import pandas as pd
import pytest

from sts_repro.evaluation.rollout import EstimateRecord, Rollout
from sts_repro.reference.trajectory import Reference
from sts_repro.report.estimator import (
    ACTIVE_H_SQ,
    ESTIMATOR_COLUMNS,
    SEAT_OFF_PHASE,
    after_seat_off,
    estimator_lines,
    estimator_metrics,
    estimator_table,
)
from sts_repro.report.stiffness import (
    STIFFNESS_COLUMNS,
    implied_stiffness,
    stiffness_markdown,
    stiffness_table,
)
from sts_repro.report.torque_floor import (
    REQUIRED_CONTROLLER,
    TorqueFloor,
    required_torque,
    torque_floor,
)

# ---------------------------------------------------------------------------- stiffness


def test_implied_stiffness_by_hand():
    # R_0 = 0.3, R_M = 0.5 deg, f = 0.1: delta = sqrt((0.25 - 0.09) / 0.1) = 1.26491 deg,
    # K = 3 Nm / delta = 2.37171 Nm/deg.
    delta, k = implied_stiffness(3.0, 0.3, 0.5, 0.1)
    assert delta == pytest.approx(1.264911, rel=1e-6)
    assert k == pytest.approx(2.371708, rel=1e-6)
    delta, k = implied_stiffness(2.0, 0.0, 0.4, 1.0)  # f = 1: the whole run
    assert (delta, k) == (pytest.approx(0.4, rel=1e-12), pytest.approx(5.0, rel=1e-12))


@pytest.mark.parametrize(("r0", "rm"), [(0.5, 0.5), (0.5, 0.4), (np.nan, 0.4), (0.1, np.inf)])
def test_implied_stiffness_is_nan_when_the_rmse_did_not_grow(r0, rm):
    delta, k = implied_stiffness(3.0, r0, rm, 0.1)
    assert math.isnan(delta) and math.isnan(k)


@pytest.mark.parametrize("fraction", [0.0, -0.1, 1.0001])
def test_implied_stiffness_refuses_a_window_outside_the_run(fraction):
    with pytest.raises(ValueError, match=rf"window_fraction={fraction}: must be in \(0, 1\]"):
        implied_stiffness(3.0, 0.1, 0.2, fraction)


def _robustness_row(controller, disturbed, joint, magnitude, rmse, diverged=False, seed=0):
    return {
        "controller": controller,
        "seed": seed,
        "disturbed_joint": disturbed,
        "joint": joint,
        "magnitude_nm": magnitude,
        "rmse_deg": rmse,
        "diverged": diverged,
    }


def planted_robustness():
    """The proposed controller's hip at 0 and 12 Nm over two seeds (means 0.2 and 0.4
    deg), its ankle at 0 and 3 Nm (0.1, 0.3), no knee at its top magnitude; rows that
    must not count: another controller, another joint's row, a diverged seed."""
    rows = [
        _robustness_row("proposed", "hip", "hip", 0.0, 0.1, seed=0),
        _robustness_row("proposed", "hip", "hip", 0.0, 0.3, seed=1),
        _robustness_row("proposed", "hip", "hip", 12.0, 0.35, seed=0),
        _robustness_row("proposed", "hip", "hip", 12.0, 0.45, seed=1),
        _robustness_row("proposed", "hip", "hip", 12.0, 50.0, diverged=True, seed=2),
        _robustness_row("proposed", "hip", "knee", 12.0, 9.0),
        _robustness_row("pid", "hip", "hip", 12.0, 9.0),
        _robustness_row("proposed", "hip", "hip", 6.0, 9.0),
        _robustness_row("proposed", "knee", "knee", 0.0, 0.2),
        _robustness_row("proposed", "knee", "knee", 6.0, 0.3),
        _robustness_row("proposed", "ankle", "ankle", 0.0, 0.1),
        _robustness_row("proposed", "ankle", "ankle", 3.0, 0.3),
    ]
    return pd.DataFrame(rows)


def test_stiffness_table_by_hand():
    table = stiffness_table(planted_robustness(), 0.1).set_index("joint")
    assert list(table.reset_index().columns) == list(STIFFNESS_COLUMNS)
    # The paper's hip: Table 10's proposed controller, 0.124 deg at 0 Nm, 0.285 at 12 Nm.
    paper_delta = math.sqrt((0.285**2 - 0.124**2) / 0.1)
    assert table.loc["hip", "magnitude_nm"] == 12.0
    assert table.loc["hip", "paper_deflection_deg"] == pytest.approx(paper_delta, rel=1e-12)
    assert table.loc["hip", "paper_nm_per_deg"] == pytest.approx(12.0 / paper_delta, rel=1e-12)
    # Ours: the seed means 0.2 and 0.4 deg.
    ours = math.sqrt((0.4**2 - 0.2**2) / 0.1)
    assert table.loc["hip", "ours_deflection_deg"] == pytest.approx(ours, rel=1e-12)
    assert table.loc["hip", "deg_reading_nm_per_deg"] == pytest.approx(12.0 / ours, rel=1e-12)
    assert table.loc["hip", "rad_reading_nm_per_deg"] == pytest.approx(
        12.0 / ours * math.pi / 180, rel=1e-12
    )
    # The ankle's top magnitude is 3 Nm (Table 10 has no ankle at 6 Nm or more).
    assert table.loc["ankle", "magnitude_nm"] == 3.0
    ankle = math.sqrt((0.3**2 - 0.1**2) / 0.1)
    assert table.loc["ankle", "deg_reading_nm_per_deg"] == pytest.approx(3.0 / ankle, rel=1e-12)
    paper_ankle = math.sqrt((0.079**2 - 0.047**2) / 0.1)
    assert table.loc["ankle", "paper_nm_per_deg"] == pytest.approx(3.0 / paper_ankle, rel=1e-12)
    # The knee was not run at its top magnitude (12 Nm): ours is missing.
    assert table.loc["knee", "magnitude_nm"] == 12.0
    assert math.isnan(table.loc["knee", "deg_reading_nm_per_deg"])
    assert np.isfinite(table.loc["knee", "paper_nm_per_deg"])


def test_stiffness_table_without_runs_is_all_missing():
    empty = planted_robustness().iloc[:0]
    table = stiffness_table(empty, 0.1)
    assert table["deg_reading_nm_per_deg"].isna().all()
    assert table["paper_nm_per_deg"].notna().all()


def test_stiffness_markdown_states_both_units():
    table = stiffness_table(planted_robustness(), 0.1)
    text = stiffness_markdown(table, 0.1)
    paper = math.sqrt((0.285**2 - 0.124**2) / 0.1)
    ours = math.sqrt((0.4**2 - 0.2**2) / 0.1)
    k = 12.0 / ours
    # Nm/deg to Nm/rad: times 180/pi; our deflection to four decimals, the paper's three.
    hip = (
        f"| hip | 12 | {paper:.3f} | {12.0 / paper:.1f} Nm/deg ({12.0 / paper * 180 / math.pi:.0f}"
        f" Nm/rad) | {ours:.4f} | {k:.1f} Nm/deg ({k * 180 / math.pi:.0f} Nm/rad) | "
        f"{k * math.pi / 180:.1f} Nm/deg ({k:.0f} Nm/rad) |"
    )
    assert hip in text.splitlines()
    knee_row = next(line for line in text.splitlines() if line.startswith("| knee"))
    assert knee_row.count("—") == 3  # our deflection and both readings missing
    assert "f = 0.1 (the disturbance window" in text


# ---------------------------------------------------------------------------- torque floor


def accelerating_reference(physics, q0, acceleration, n=6, dt_s=0.01):
    """Both legs from ``q0`` at a constant ``acceleration`` (rad/s^2), from rest."""
    t = np.arange(n) * dt_s
    q = q0[None, :] + 0.5 * acceleration[None, :] * t[:, None] ** 2
    qd = acceleration[None, :] * t[:, None]
    qdd = np.broadcast_to(acceleration, (n, 3)).copy()
    trunk = np.full(n, 0.3)
    zero = np.zeros(n)
    return Reference(t, q, qd, qdd, np.zeros(n, dtype=int), trunk, zero, zero)


def test_required_torque_is_mass_matrix_times_acceleration_plus_bias(physics):
    # f = M(q) qdd + c(q, qd) - f_passive, from MuJoCo's forward quantities (not its
    # inverse dynamics), each leg half of the two legs' sum.
    q0 = np.deg2rad([60.0, 80.0, 12.0])
    reference = accelerating_reference(physics, q0, np.array([-4.0, -6.0, -1.5]))
    model = physics.model.ptr
    flags = model.opt.disableflags
    torque = required_torque(physics, reference)
    assert model.opt.disableflags == flags
    qpos, qvel, qacc = physics.reference_states(reference)
    data = mujoco.MjData(model)
    dof = np.asarray(physics.dof_index)
    m_qdd = np.zeros(model.nv)
    for k in range(len(reference)):
        data.qpos[:], data.qvel[:] = qpos[k], qvel[k]
        mujoco.mj_forward(model, data)
        mujoco.mj_mulM(model, data, m_qdd, qacc[k])
        force = m_qdd + data.qfrc_bias - data.qfrc_passive
        np.testing.assert_allclose(torque[k], 0.5 * force[dof].sum(axis=0), rtol=1e-7, atol=1e-7)
    # The motion moves the torque: not the static one.
    assert not np.allclose(torque[-1], torque[0], rtol=1e-3)


def test_torque_floor_by_hand(physics):
    q0 = np.deg2rad([60.0, 80.0, 12.0])
    reference = accelerating_reference(physics, q0, np.array([-4.0, -6.0, -1.5]), n=8)
    full = required_torque(physics, reference)
    floor = torque_floor(physics, reference, 3)
    # Zero before the seat-off sample; the RMS over samples 1..N-1; the peak from it on.
    kept = full.copy()
    kept[:3] = 0.0
    rms = np.sqrt((kept[1:] ** 2).sum(axis=0) / (len(reference) - 1))
    np.testing.assert_allclose(floor.rms_nm, rms, rtol=1e-12)
    np.testing.assert_allclose(floor.peak_nm, np.abs(full[3:]).max(axis=0), rtol=1e-12)
    assert floor.seat_off_s == pytest.approx(0.03, abs=1e-12)
    at_zero = torque_floor(physics, reference, 0)
    np.testing.assert_allclose(at_zero.peak_nm, np.abs(full).max(axis=0), rtol=1e-12)
    np.testing.assert_allclose(at_zero.rms_nm, np.sqrt((full[1:] ** 2).mean(axis=0)), rtol=1e-12)
    last = torque_floor(physics, reference, len(reference) - 1)
    np.testing.assert_allclose(last.peak_nm, np.abs(full[-1]), rtol=1e-12)
    for bad in (-1, len(reference)):
        with pytest.raises(ValueError, match=rf"seat_off_index={bad} outside the reference"):
            torque_floor(physics, reference, bad)


def test_torque_floor_rows():
    floor = TorqueFloor(np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0, 6.0]), 0.5)
    rows = floor.rows()
    assert list(rows.columns) == ["controller", "joint", "rms_torque_nm", "peak_torque_nm"]
    assert rows.to_dict("list") == {
        "controller": [REQUIRED_CONTROLLER] * 3,
        "joint": ["hip", "knee", "ankle"],
        "rms_torque_nm": [1.0, 2.0, 3.0],
        "peak_torque_nm": [4.0, 5.0, 6.0],
    }
    assert REQUIRED_CONTROLLER == "required"


# ---------------------------------------------------------------------------- estimator


def known_rollout(h_sq_after, f_hat_after, f_true_after, torque_after, a):
    """Three ticks before seat-off (tick 0 and two more, with values that must not count)
    and the given ticks after it, the same on both legs and every joint."""
    after = len(h_sq_after)
    n = 3 + after

    def column(before, values):
        series = np.concatenate([before, np.asarray(values, dtype=float)])
        return np.repeat(series[:, None, None], 2, axis=1).repeat(3, axis=2)

    h_sq = column([np.nan, 5.0, 5.0], h_sq_after)
    f_hat = column([0.0, 100.0, 100.0], f_hat_after)
    f_true = column([np.nan, -100.0, -100.0], f_true_after)
    torque = column([0.0, 50.0, 50.0], torque_after)
    phase = np.r_[[0, 1, SEAT_OFF_PHASE - 1], np.full(after, SEAT_OFF_PHASE)]
    phase[-1] = SEAT_OFF_PHASE + 1  # a later phase counts too
    estimate = EstimateRecord(f_hat, f_true, h_sq, np.asarray(a, dtype=float), "rad")
    t = np.arange(n) * 1e-3
    zeros = np.zeros((n, 2, 3))
    return Rollout(
        "known", t, zeros, zeros[:, 0], torque, np.zeros((n, 1)), phase, None, False, None,
        seed=3, estimate=estimate,
    )  # fmt: skip


def test_estimator_metrics_on_known_signals():
    # After seat-off: ||h||^2 = 0.05, 0.1 (the threshold: not active), 0.2, 0.4; F-hat
    # -2, -4, 2, 0 against F = -1, -4, 4, 2; torque 1, 2, 3, 4 Nm; a = (2, 4, 0.5).
    run = known_rollout(
        [0.05, ACTIVE_H_SQ, 0.2, 0.4], [-2.0, -4.0, 2.0, 0.0], [-1.0, -4.0, 4.0, 2.0],
        [1.0, 2.0, 3.0, 4.0], [2.0, 4.0, 0.5],
    )  # fmt: skip
    rows = {r["joint"]: r for r in estimator_metrics(run)}
    assert list(rows["hip"]) == list(ESTIMATOR_COLUMNS)
    tau = np.array([1.0, 2.0, 3.0, 4.0])
    f_hat = np.array([-2.0, -4.0, 2.0, 0.0])
    for joint, a in (("hip", 2.0), ("knee", 4.0), ("ankle", 0.5)):
        r = rows[joint]
        assert (r["controller"], r["seed"], r["error_unit"]) == ("known", 3, "rad")
        assert r["active_share"] == 0.5
        assert r["mean_h_sq"] == pytest.approx((0.05 + 0.1 + 0.2 + 0.4) / 4, rel=1e-12)
        assert r["f_rms"] == pytest.approx(math.sqrt((1 + 16 + 16 + 4) / 4), rel=1e-12)
        assert r["f_error_rms"] == pytest.approx(math.sqrt((1 + 0 + 4 + 4) / 4), rel=1e-12)
        tau_hat = -f_hat / a
        assert r["torque_share"] == pytest.approx(tau_hat @ tau / (tau @ tau), rel=1e-12)
        assert r["estimate_torque_rms_nm"] == pytest.approx(
            math.sqrt(np.mean(tau_hat**2)), rel=1e-12
        )
        assert r["torque_rms_nm"] == pytest.approx(math.sqrt(30 / 4), rel=1e-12)
    # The hip's share by hand: tau-hat = (1, 2, -1, 0), sum tau-hat tau = 2, sum tau^2 = 30.
    assert rows["hip"]["torque_share"] == pytest.approx(2 / 30, rel=1e-12)


def test_estimator_mask_and_zero_torque():
    run = known_rollout([1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [0.0, 0.0], [1.0, 1.0, 1.0])
    mask = after_seat_off(run)
    assert mask.tolist() == [False, False, False, True, True]
    # Seat-off at tick 0 still leaves tick 0 out (before any command).
    run.phase[:] = SEAT_OFF_PHASE
    assert after_seat_off(run).tolist() == [False, True, True, True, True]
    # No torque after seat-off: the share is undefined, the RMS zero.
    rows = estimator_metrics(known_rollout([1.0], [1.0], [1.0], [0.0], [1.0, 1.0, 1.0]))
    assert math.isnan(rows[0]["torque_share"]) and rows[0]["torque_rms_nm"] == 0.0


def test_estimator_refuses_a_run_without_its_record():
    run = known_rollout([1.0], [1.0], [1.0], [1.0], [1.0, 1.0, 1.0])
    bare = Rollout(
        "bare", run.t, run.q, run.q_ref, run.torque, run.qpos, run.phase, None, False, None
    )
    with pytest.raises(ValueError, match="run 'bare' has no estimator record"):
        estimator_metrics(bare)
    table = estimator_table([bare, run])
    assert list(table.columns) == list(ESTIMATOR_COLUMNS)
    assert len(table) == 3 and str(table["seed"].dtype) == "Int64"


def test_one_seed_is_not_a_mean_over_seeds():
    run = known_rollout([1.0], [1.0], [1.0], [1.0], [1.0, 1.0, 1.0])
    (line,) = estimator_lines(estimator_table([run]))
    assert line.startswith("known: the estimate supplies ")
    assert "mean over" not in line


def test_the_floor_ignores_the_seat_and_the_weld(physics):
    # Pressed into the seat (its contacts active), the floor is still the tree's inverse
    # dynamics without constraints: at rest, the bias force less the passive one.
    q = np.deg2rad([67.2, 96.0, 18.0])
    n = 2
    zero = np.zeros((n, 3))
    reference = Reference(
        np.arange(n) * 1e-3, np.tile(q, (n, 1)), zero, zero, np.zeros(n, dtype=int),
        np.full(n, np.deg2rad(24.4)), zero[:, 0], zero[:, 0],
    )  # fmt: skip
    torque = required_torque(physics, reference)
    model = physics.model.ptr
    data = mujoco.MjData(model)
    qpos, qvel, _ = physics.reference_states(reference)
    data.qpos[:], data.qvel[:] = qpos[0], qvel[0]
    mujoco.mj_forward(model, data)
    assert data.ncon > 0  # the thighs press on the seat
    force = data.qfrc_bias - data.qfrc_passive
    dof = np.asarray(physics.dof_index)
    np.testing.assert_allclose(torque[0], 0.5 * force[dof].sum(axis=0), rtol=1e-7, atol=1e-7)


def test_estimator_lines_say_when_a_run_never_leaves_the_seat():
    import pandas as pd

    from sts_repro.report.estimator import estimator_lines

    table = pd.DataFrame(
        {
            "controller": ["mfac"] * 3,
            "seed": pd.array([None] * 3, dtype="Int64"),
            "joint": ["hip", "knee", "ankle"],
            "torque_share": [float("nan")] * 3,
            "active_share": [float("nan")] * 3,
            "f_error_rms": [float("nan")] * 3,
            "f_rms": [float("nan")] * 3,
            "error_unit": ["deg"] * 3,
        }
    )
    (line,) = estimator_lines(table)
    assert line == "mfac: no tick after seat-off, nothing to measure."
    assert "nan" not in line


def test_the_report_takes_the_mean_over_a_recordings_rises():
    import numpy as np
    import pandas as pd

    from sts_repro.report.rises import mean_over_rises
    from sts_repro.report.tables import prepare_metrics

    def row(rise, rmse, diverged, time_s):
        return {
            "controller": "pid", "rise": rise, "seed": None, "joint": "hip",
            "rmse_deg": rmse, "mae_deg": rmse / 2, "peak_error_deg": 2 * rmse,
            "rms_torque_nm": 10 * rmse, "peak_torque_nm": 20 * rmse,
            "diverged": diverged, "diverged_time_s": time_s, "cop_outside_s": rmse,
        }  # fmt: skip

    two = prepare_metrics(pd.DataFrame([row(1, 1.0, False, None), row(2, 3.0, True, 4.5)]))
    (mean,) = mean_over_rises(two).to_dict("records")
    assert mean["rmse_deg"] == 2.0 and mean["peak_torque_nm"] == 40.0
    assert mean["cop_outside_s"] == 2.0
    assert bool(mean["diverged"]) and mean["diverged_time_s"] == 4.5
    assert np.isnan(mean["rise"])
    one = prepare_metrics(pd.DataFrame([row(1, 1.0, False, None)]))
    assert mean_over_rises(one) is one
