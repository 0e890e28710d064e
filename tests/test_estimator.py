"""The estimator's record and metrics: planted cases where F, F-hat and the torque are
known, the record's alignment with the controller's law, the .npz and rerun round trips."""

import numpy as np
import pytest

from sts_repro.evaluation.rollout import EstimateRecord, Rollout, estimate_record
from sts_repro.report.estimator import (
    ACTIVE_H_SQ,
    SEAT_OFF_PHASE,
    estimator_lines,
    estimator_metrics,
    estimator_table,
)

from .conftest import compose_config

K = 101


def planted_rollout(seat_off=41, seed=None):
    """A run whose torque is 40 Nm on every joint, F-hat supplies a quarter of it after
    seat-off (and three times it, with the opposite sign, before), F-hat misses F by 3
    (error unit/s^2), and ||h||^2 is above the threshold on 60 % of the ticks after
    seat-off."""
    a = np.array([2.0, 4.0, 8.0])
    torque = np.full((K, 2, 3), 40.0)
    phase = np.where(np.arange(K) >= seat_off, SEAT_OFF_PHASE, 0)
    f_hat = np.where(
        (np.arange(K) >= seat_off)[:, None, None], -0.25 * a * torque, 3.0 * a * torque
    )
    f_hat[0] = 0.0
    f_true = f_hat + 3.0
    f_true[0] = np.nan
    after = np.flatnonzero(np.arange(K) >= seat_off)
    h_sq = np.full((K, 2, 3), 1e-9)
    h_sq[after[: int(0.6 * len(after))]] = 0.9
    h_sq[0] = np.nan
    estimate = EstimateRecord(f_hat, f_true, h_sq, a, "deg")
    t = np.arange(K) * 1e-3
    zeros = np.zeros((K, 2, 3))
    return Rollout(
        "planted", t, zeros, zeros[:, 0], torque, np.zeros((K, 1)), phase, None, False, None,
        seed=seed, estimate=estimate,
    )  # fmt: skip


def test_planted_share_error_and_activation():
    rows = {r["joint"]: r for r in estimator_metrics(planted_rollout())}
    for joint in ("hip", "knee", "ankle"):
        assert rows[joint]["torque_share"] == pytest.approx(0.25)
        assert rows[joint]["f_error_rms"] == pytest.approx(3.0)
        assert rows[joint]["active_share"] == pytest.approx(0.6, abs=0.02)
        assert rows[joint]["torque_rms_nm"] == pytest.approx(40.0)
        assert rows[joint]["estimate_torque_rms_nm"] == pytest.approx(10.0)
    lines = estimator_lines(estimator_table([planted_rollout()]))
    assert lines == [
        f"planted: the estimate supplies 25 % of the hip torque after seat-off (knee 25 %, "
        f"ankle 25 %); ||h||^2 > {ACTIVE_H_SQ:g} on 60 % of the hip's ticks after seat-off; "
        "F-hat's error RMS 3 against an F of RMS 17 deg/s^2 (hip)."
    ]


def test_the_ticks_before_seat_off_do_not_count():
    # Control: with seat-off at tick 1 the opposing estimate before it enters the share.
    late = {r["joint"]: r for r in estimator_metrics(planted_rollout(seat_off=41))}
    early = {r["joint"]: r for r in estimator_metrics(planted_rollout(seat_off=1))}
    assert late["hip"]["torque_share"] == pytest.approx(0.25)
    assert early["hip"]["torque_share"] == pytest.approx(0.25)
    mixed = planted_rollout(seat_off=41)
    mixed.phase[1:] = SEAT_OFF_PHASE  # the phases say seat-off at tick 1
    share = {r["joint"]: r for r in estimator_metrics(mixed)}["hip"]["torque_share"]
    assert share == pytest.approx((40 * 3.0 * -1 + 60 * 0.25) / 100)


def test_a_run_before_seat_off_has_nan_metrics():
    rows = estimator_metrics(planted_rollout(seat_off=K + 5))
    assert all(np.isnan(r["torque_share"]) and np.isnan(r["active_share"]) for r in rows)


def test_seeded_lines_are_means_over_seeds():
    table = estimator_table([planted_rollout(seed=0), planted_rollout(seed=1)])
    (line,) = estimator_lines(table)
    assert line.startswith("planted (mean over 2 seeds): the estimate supplies 25 %")


class _Planted:
    """Stands in for an RBF-MFAC: a known per-tick record and model gain."""

    error_unit = "rad"
    a = np.array([2.0, 3.0, 4.0])

    def __init__(self, n):
        self.f = np.arange(n * 6, dtype=float).reshape(n, 2, 3)

    def estimate_record(self):
        return self.f, np.ones_like(self.f)


def test_the_lumped_term_is_measured_acceleration_minus_a_tau():
    n, dt = 50, 1e-3
    qdd = np.array([[1.0, -2.0, 3.0], [0.5, 0.0, -1.0]])
    qd = np.arange(n)[:, None, None] * dt * qdd
    torque = np.tile(np.array([[10.0, 20.0, 30.0], [1.0, 2.0, 3.0]]), (n, 1, 1))
    controller = _Planted(n - 1)
    record = estimate_record(controller, qd, torque, dt)
    np.testing.assert_allclose(
        record.f_true[1:], np.broadcast_to(qdd - controller.a * torque[0], (n - 1, 2, 3))
    )
    assert np.isnan(record.f_true[0]).all() and np.all(record.f_hat[0] == 0)
    np.testing.assert_array_equal(record.f_hat[1:], controller.f)  # call i is tick i + 1


@pytest.mark.slow
def test_the_record_is_the_laws_estimate_at_each_tick(tmp_path):
    from sts_repro.runs.controller import build_for_reference, run_controller
    from sts_repro.runs.subject import load_stage_reference
    from sts_repro.stages.reference import run as reference_run
    from sts_repro.task import SitToStandPhysics

    reference_run(compose_config("reference", f"paths.artifacts_dir={tmp_path}"))
    cfg = compose_config("evaluate", f"paths.artifacts_dir={tmp_path}", "evaluation.duration_s=4.0")
    reference = load_stage_reference(cfg)
    physics = SitToStandPhysics.from_config(cfg.plant, reference.seated_posture_deg())
    controller = build_for_reference(cfg.ablation.rbf_mfac_active, physics, reference)
    (run,) = run_controller(cfg, cfg.ablation.rbf_mfac_active, reference)
    # The torque over the tick ending at k came from the state at k - 1.
    qd = run.qvel[:, physics.dof_index]
    for k in (1, 1500, len(run.t) - 1):
        ref = [np.broadcast_to(v[k - 1], (2, 3)) for v in (reference.q, reference.qd)]
        x = np.stack([run.q[k - 1], qd[k - 1], *ref], axis=-1)
        h = controller.activation(x)
        np.testing.assert_allclose(run.estimate.h_sq[k], np.sum(h**2, axis=-1), rtol=1e-9)
    # The estimate supplies torque along the motion (and the .npz keeps the record).
    rows = {r["joint"]: r for r in estimator_metrics(run)}
    assert rows["hip"]["active_share"] == 1.0 and rows["hip"]["torque_share"] > 0.3
    back = Rollout.from_npz(run.to_npz(tmp_path / "run.npz"))
    np.testing.assert_array_equal(back.estimate.f_hat, run.estimate.f_hat)
    np.testing.assert_array_equal(back.estimate.f_true, run.estimate.f_true)
    assert back.estimate.error_unit == "deg"
    assert back.every(10).estimate.h_sq.shape == run.estimate.h_sq[::10].shape


@pytest.mark.slow
def test_rerun_holds_the_estimator_series(tmp_path):
    from sts_repro.logging.recording import entity_components
    from sts_repro.logging.rollout import write_evaluation_recording

    run = planted_rollout()
    path = write_evaluation_recording(tmp_path / "e.rrd", [run])
    contents = entity_components(path)
    for quantity in ("h_sq", "f_hat", "f_true"):
        for joint in ("hip", "knee", "ankle"):
            entity = f"/evaluate/planted/{joint}/estimator/{quantity}/right"
            assert contents[entity]["Scalars:scalars"] == K
