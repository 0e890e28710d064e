"""The reference stage: processing, phases, the balance-solved synthetic cycle with its
trunk, the plant's start at the first sample, artifacts."""

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from sts_repro.reference.io import ReferenceDataError, load_reference, load_reference_meta
from sts_repro.reference.phases import PhaseRule, detect_phase_events, label_phases
from sts_repro.reference.processing import (
    ProcessingSettings,
    band_power_ratio_db,
    lowpass_zero_phase,
    process_kinematics,
)
from sts_repro.reference.trajectory import FORMAT_VERSION, PHASES

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


def compose_reference(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="reference", overrides=list(overrides))


@pytest.fixture(scope="module")
def default_reference():
    from sts_repro.runs.subject import build_reference

    return build_reference(compose_reference())


@pytest.fixture(scope="module")
def physics_default(default_reference):
    """The plant the default reference runs on: seated at its first sample."""
    from sts_repro.task import SitToStandPhysics

    ref, _ = default_reference
    return SitToStandPhysics.from_config(compose_reference().plant, ref.seated_posture_deg())


# -- processing ----------------------------------------------------------------------------


def test_zero_phase_lowpass_keeps_slow_motion_and_removes_noise():
    rate = 100.0
    t = np.arange(300) / rate
    slow = np.sin(2 * np.pi * 1.0 * t)
    noise = 0.2 * np.sin(2 * np.pi * 20.0 * t)
    out = lowpass_zero_phase(np.column_stack([slow + noise]), rate, 6.0, 4)[:, 0]
    inner = slice(50, 250)  # away from the edge padding
    # 1 Hz through within 0.1 % of its amplitude and without lag; 20 Hz down by more than
    # 60 dB. Measured: the residual (both) peaks at 4.1e-5, 74 dB below the 20 Hz input.
    np.testing.assert_allclose(out[inner], slow[inner], atol=1e-3)
    residual = out[inner] - slow[inner]
    assert 20 * np.log10(np.abs(residual).max() / 0.2) < -60


def test_processing_resamples_10s_at_1khz_with_spline_derivatives():
    rate = 100.0
    t_raw = np.arange(151) / rate  # 1.5 s of data
    q_raw = np.column_stack([np.sin(2 * np.pi * 0.5 * t_raw)] * 3) * [1.0, 0.5, 0.1]
    settings = ProcessingSettings()
    kin, window = process_kinematics(t_raw, q_raw, settings, window_s=(0.2, 1.2))
    assert window == (0.2, 1.2)
    assert kin.t.shape == (10001,) and kin.t[0] == 0.0 and kin.t[-1] == 10.0
    np.testing.assert_allclose(np.diff(kin.t), 1e-3, atol=1e-12)
    # Time stretched by 10: angle at t' is the raw angle at 0.2 + t'/10, and the
    # derivatives scale by 1/10 and 1/100 (0.5 Hz passes the 6 Hz filter unchanged).
    w = 2 * np.pi * 0.5
    src = 0.2 + kin.t / 10.0
    # Bounds about twice the measured worst errors (q 8.5e-5, qd 4.5e-4, qdd 1.1e-3).
    np.testing.assert_allclose(kin.q[:, 0], np.sin(w * src), atol=2e-4)
    np.testing.assert_allclose(kin.qd[:, 0], w * np.cos(w * src) / 10.0, atol=1e-3)
    np.testing.assert_allclose(kin.qdd[:, 0], -(w**2) * np.sin(w * src) / 100.0, atol=2e-3)


def test_processing_refuses_a_window_outside_the_data():
    t_raw = np.arange(100) / 100.0
    with pytest.raises(ReferenceDataError, match="rise window"):
        process_kinematics(t_raw, np.zeros((100, 3)), ProcessingSettings(), (0.5, 2.0))


def test_default_reference_has_10001_samples_and_no_content_above_10hz(default_reference):
    ref, _ = default_reference
    assert len(ref) == 10001
    assert ref.t[0] == 0.0 and ref.t[-1] == 10.0 and abs(ref.dt_s - 1e-3) < 1e-12
    # Content above 10 Hz is more than 70 dB below the signal (measured: 99 dB or more
    # below, the least for the knee angle).
    for key in ("q", "qd"):
        ratio_db = band_power_ratio_db(getattr(ref, key), 1000.0, 10.0)
        assert np.all(ratio_db < -70.0), (key, ratio_db)
    # The check can fail: a 0.1 deg, 15 Hz ripple on the hip is seen (-51 dB).
    ripple = ref.q[:, 0] + np.deg2rad(0.1) * np.sin(2 * np.pi * 15.0 * ref.t)
    assert band_power_ratio_db(ripple, 1000.0, 10.0)[0] > -70.0


# -- phases --------------------------------------------------------------------------------


def test_phases_follow_the_kinematic_events(default_reference):
    ref, meta = default_reference
    assert ref.phase.dtype.kind == "i" and set(np.unique(ref.phase)) == set(range(len(PHASES)))
    assert np.all(np.diff(ref.phase) >= 0)  # one pass through the five phases
    so = meta["seat_off_index"]
    assert ref.phase[so] == PHASES.index("Mid-Stand") and ref.phase[so - 1] == 1
    knee = np.rad2deg(ref.q[:, 1])
    stand = int(np.argmax(ref.phase == PHASES.index("Stand")))
    halfway = 0.5 * (knee[so] + knee[so:].min())
    assert abs(knee[stand] - halfway) < 0.5
    # Seated ends where hip flexion exceeds onset_fraction (5 %) of its peak speed.
    seated_speed = np.abs(ref.qd[ref.phase == 0, 0])
    assert seated_speed.max() <= 0.05 * ref.qd[:so, 0].max() + 1e-12


def test_phase_rule_on_a_hand_made_motion():
    t = np.linspace(0.0, 10.0, 1001)
    hold = np.clip((t - 1.0) / 3.0, 0, 1)
    hip = np.deg2rad(80 + 20 * np.sin(np.pi / 2 * hold) - 100 * np.clip((t - 4) / 4, 0, 1))
    knee = np.deg2rad(90 * (1 - np.clip((t - 4) / 4, 0, 1)))
    q = np.column_stack([hip, knee, np.zeros_like(t)])
    qd = np.gradient(q, t, axis=0)
    events = detect_phase_events(q, qd, PhaseRule())
    assert abs(t[events.seat_off] - 4.0) < 0.02  # hip peak
    assert abs(t[events.starts[1]] - 1.0) < 0.05  # trunk flexion onset
    assert abs(t[events.starts[3]] - 6.0) < 0.02  # knee half way
    assert abs(t[events.starts[4]] - 7.8) < 0.02  # 95 % of both extensions
    labels = label_phases(events, len(t))
    assert labels[0] == 0 and labels[-1] == 4


# -- the synthetic cycle -------------------------------------------------------------------


def test_synthetic_shape_starts_at_its_seated_posture(default_reference):
    ref, meta = default_reference
    cfg = compose_reference()
    joints = ("hip", "knee", "ankle", "trunk", "shoulder", "elbow")
    seated = [cfg.plant.postures_deg.seated[j] for j in joints]
    deg = np.rad2deg(np.column_stack([ref.q, ref.human_q]))
    np.testing.assert_allclose(deg[0], seated, atol=0.05)
    np.testing.assert_allclose(deg[-1], 0.0, atol=0.05)
    np.testing.assert_allclose(ref.qd[[0, -1]], 0.0, atol=1e-3)
    np.testing.assert_allclose(ref.trunk_qd[[0, -1]], 0.0, atol=1e-3)
    so = meta["seat_off_index"]
    assert np.all(deg[:so, 1] > seated[1] - 0.5)  # knee held while the hips are on the seat
    assert np.all(deg[:so, 2] > seated[2] - 0.5)  # and the ankle


def test_synthetic_default_meets_the_normative_ranges(default_reference):
    """The landmarks of the default rise against published sit-to-stand kinematics (the
    docs/reproduction-notes.md): seated knee ~90 deg; trunk (lumbar) flexion 30-45 deg
    peaking at seat-off; seat-off at 35-45 % of the cycle, where the knee starts to
    extend; hip peak 90-105 deg; seated ankle 5-15 deg, reachable with the arms swung
    forward (shoulder flexion peaking at seat-off, as the shared recording's)."""
    ref, meta = default_reference
    deg = np.rad2deg(np.column_stack([ref.q, ref.human_q]))
    n = len(ref) - 1
    so = meta["seat_off_index"]
    assert 85.0 <= deg[0, 1] <= 95.0
    assert 5.0 <= deg[0, 2] <= 15.0 + 1e-9
    assert np.rad2deg(ref.q[:, 2]).max() <= deg[0, 2] + 0.01  # the ankle never rises
    # The arm swing: the shoulder flexes to its peak at seat-off, then comes back.
    assert deg[:, 4].max() > deg[0, 4] + 60.0
    assert abs(int(np.argmax(deg[:, 4])) - so) / n < 0.02
    assert 0.35 <= so / n <= 0.45
    assert 30.0 <= deg[:, 3].max() <= 45.0
    assert abs(int(np.argmax(deg[:, 3])) - so) / n < 0.02  # the trunk peaks at seat-off
    assert 90.0 <= deg[:, 0].max() <= 105.0
    assert abs(int(np.argmax(deg[:, 0])) - so) / n < 0.02
    knee_speed = np.rad2deg(ref.qd[:, 1])
    assert np.all(knee_speed[:so] > -0.05)  # no extension before seat-off ...
    assert np.all(knee_speed[so + int(0.01 * n) : so + int(0.3 * n)] < -0.05)  # ... then it does


def test_synthetic_keeps_com_and_cop_over_the_feet_after_seat_off(
    default_reference, physics_default
):
    # Trunk and hip flexion on the seat bring the COM 2 cm inside the heel at seat-off;
    # from there the ankle keeps it between that and the upright posture's.
    from sts_repro.reference.plant_check import static_check

    ref, meta = default_reference
    assert meta["synthetic"]["seat_off_hip_needed_deg"] is not None
    check = static_check(physics_default, ref, meta["seat_off_index"])
    assert check.com_outside_feet_m == 0.0
    heel = check.support_x_m[0]
    assert check.com_x_range_m[0] > heel + 0.01  # inside by most of the 2 cm margin
    assert np.all(check.static_torque_nm < check.torque_limit_nm)
    assert check.cop.seconds_outside == 0.0  # by inverse dynamics: the motion, not the pose
    assert np.nanmin(check.cop.x) > heel + 0.01


def test_the_check_starts_where_the_hips_leave_the_seat_if_before_seat_off(
    default_reference, physics_default
):
    # The default cycle holds the knee and ankle on the seat: the hips leave it only
    # after seat-off. Extending the knee from the first sample lifts them at once, and
    # the check (which assumes no seat force) must start there, not at the hip peak.
    from sts_repro.reference.plant_check import hips_leave_seat_index, static_check

    ref, meta = default_reference
    so = meta["seat_off_index"]
    lift = hips_leave_seat_index(physics_default, ref)
    assert lift is not None and lift >= so
    check = static_check(physics_default, ref, so)
    assert check.feet_only_from_s == ref.t[so]

    ramp = np.linspace(0.0, 1.0, len(ref))
    q = ref.q.copy()
    q[:, 1] = ref.q[0, 1] - np.deg2rad(10.0) * ramp  # the knee extends 10 deg over the run
    early = dataclasses.replace(ref, q=q, qd=np.gradient(q, ref.t, axis=0))
    lift = hips_leave_seat_index(physics_default, early)
    assert lift is not None and 0 < lift < so
    check = static_check(physics_default, early, so)
    assert check.feet_only_from_s == pytest.approx(early.t[lift])
    assert check.hips_leave_seat_s == pytest.approx(early.t[lift])
    assert check.cop.t[0] == pytest.approx(early.t[lift])


def test_the_arm_swing_is_what_lets_the_default_seated_ankle_reach_the_heel():
    """A control of the default's seated ankle: with the arms held along the torso the
    same seated posture cannot bring the COM over the heel at seat-off."""
    from sts_repro.runs.subject import build_reference

    ref, meta = build_reference(compose_reference())
    assert meta["synthetic"]["seat_off_hip_needed_deg"] <= 105.0
    along = compose_reference(
        "reference.synthetic.seat_off_arms_deg.shoulder=0",
        "reference.synthetic.seat_off_arms_deg.elbow=0",
        "plant.postures_deg.seated.shoulder=0",
        "plant.postures_deg.seated.elbow=0",
    )
    _, meta_along = build_reference(along)
    needed = meta_along["synthetic"]["seat_off_hip_needed_deg"]
    assert needed is None or needed > 105.0


def test_synthetic_with_the_recorded_seated_ankle_enters_the_support_after_seat_off():
    # With the recording's seated ankle (7 deg) trunk and hip flexion on the seat cannot
    # put the COM over the heel within the hip range: the cycle leans as far as it can
    # and the COM enters the support as the ankle and knee let it, and stays.
    from sts_repro.reference.plant_check import static_check
    from sts_repro.runs.subject import build_reference
    from sts_repro.task import SitToStandPhysics

    cfg = compose_reference(
        "plant.postures_deg.seated.ankle=7", "plant.postures_deg.seated.knee=90"
    )
    ref, meta = build_reference(cfg)
    assert meta["synthetic"]["seat_off_hip_needed_deg"] is None
    physics = SitToStandPhysics.from_config(cfg.plant, ref.seated_posture_deg())
    so = meta["seat_off_index"]
    heel, toe = physics.support_x_range()
    com = np.empty(len(ref) - so)
    for n, i in enumerate(range(so, len(ref))):
        physics.set_posture(ref.q[i], ref.trunk_q[i], ref.arm_q[i])
        com[n] = physics.center_of_mass()[0]
    inside = (com >= heel) & (com <= toe)
    first_in = int(np.argmax(inside))
    assert first_in > 0 and np.all(inside[first_in:])  # once in, it stays over the feet
    check = static_check(physics, ref, so)
    assert check.com_outside_feet_m == pytest.approx(max(0.0, heel - com.min()), abs=1e-9)
    assert check.cop.seconds_outside > 0.0


def test_the_plant_starts_at_the_first_sample_of_either_source(default_reference, tmp_path):
    """Seated at the reference's first sample, synthetic or recorded: zero start error."""
    from sts_repro.runs.subject import build_reference
    from sts_repro.task import SitToStand, SitToStandPhysics
    from tests.conftest import JointPD
    from tests.test_reference_opensim import write_mot

    recording = write_mot(tmp_path / "rise.mot")
    opensim = build_reference(
        compose_reference("reference=opensim", f"reference.opensim.path={recording}")
    )
    for ref, _ in (default_reference, opensim):
        plant = compose_reference().plant
        physics = SitToStandPhysics.from_config(plant, ref.seated_posture_deg())
        SitToStand(ref, JointPD()).initialize_episode(physics)
        np.testing.assert_allclose(physics.joint_angles(), ref.q[[0, 0]], atol=1e-12)
        assert physics.trunk_angle() == pytest.approx(ref.trunk_q[0], abs=1e-12)
        seated_human = physics.data.qpos[physics.human_qpos_index]
        np.testing.assert_allclose(seated_human, ref.human_q[0, physics.human_columns], atol=1e-12)
    assert np.abs(opensim[0].arm_q[0]).min() > np.deg2rad(10.0)  # the arms really start bent


def _opensim_recordings(tmp_path):
    from tests.test_reference_opensim import RECORDING_MOT, write_mot

    paths = [write_mot(tmp_path / "rise.mot")]
    return paths + ([RECORDING_MOT] if RECORDING_MOT.is_file() else [])


def test_on_a_recording_the_hips_stay_on_the_seat_until_seat_off(tmp_path):
    """The recorded knee and ankle drift while seated (the written file's ankle, the
    shared recording's knee and ankle); held while seated (the default) the plant's
    hips leave the seat after seat-off; with the drift (``seated=recorded``, the
    control) they leave it long before."""
    from sts_repro.reference.plant_check import hips_leave_seat_index
    from sts_repro.runs.subject import build_reference
    from sts_repro.task import SitToStandPhysics

    for path in _opensim_recordings(tmp_path):
        found = {}
        for rule in ("hold", "recorded"):
            cfg = compose_reference(
                "reference=opensim",
                f"reference.opensim.path={path}",
                f"reference.opensim.seated={rule}",
            )
            ref, meta = build_reference(cfg)
            physics = SitToStandPhysics.from_config(cfg.plant, ref.seated_posture_deg())
            lift = hips_leave_seat_index(physics, ref)
            found[rule] = (lift, meta["seat_off_index"])
        lift, so = found["hold"]
        assert lift is not None and lift >= so - 5, path  # within 5 ms of seat-off, or after
        lift, so = found["recorded"]
        assert lift is not None and lift < so - 500, path


# -- the stage and its artifact ------------------------------------------------------------


def test_stage_writes_npz_csv_and_figures(tmp_path, caplog):
    from sts_repro.stages.reference import run

    cfg = compose_reference(
        f"paths.reference_dir={tmp_path}", f"paths.rerun_dir={tmp_path / 'rerun'}"
    )
    with caplog.at_level(logging.INFO, logger="sts_repro.stages.reference"):
        result = run(cfg)
    out = caplog.text
    assert "COM outside the feet by at most" in out and "static torque per side" in out
    assert "COP of the feet" in out and "trunk 24.4" in out
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == [
        "reference.csv",
        "reference.npz",
        "reference_fig3.pdf",
        "reference_fig3.png",
        "rerun",
    ]
    from sts_repro.logging.recording import entity_components

    entities = entity_components(tmp_path / "rerun" / "reference.rrd")
    assert any(e.startswith("/reference/knee/angle_deg") for e in entities)
    assert any(e.startswith("/reference/trunk/angle_deg") for e in entities)
    assert (tmp_path / "reference_fig3.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "reference_fig3.pdf").read_bytes()[:5] == b"%PDF-"
    ref = load_reference(tmp_path / "reference.npz")
    np.testing.assert_array_equal(ref.q, result["reference"].q)
    np.testing.assert_array_equal(ref.trunk_q, result["reference"].trunk_q)
    np.testing.assert_array_equal(ref.arm_q, result["reference"].arm_q)
    meta = load_reference_meta(tmp_path / "reference.npz")
    assert meta["source"] == "synthetic" and meta["seat_off_index"] > 0
    assert result["com_outside_feet_m"] == meta["static_check"]["com_outside_feet_m"]
    csv = (tmp_path / "reference.csv").read_text().splitlines()
    assert csv[0].startswith(
        "t_s,hip_q_rad,knee_q_rad,ankle_q_rad,trunk_q_rad,shoulder_q_rad,elbow_q_rad,hip_qd_rad_s"
    )
    assert len(csv) == 1 + 10001
    row = csv[5000].split(",")
    np.testing.assert_allclose(float(row[2]), ref.q[4999, 1], rtol=1e-8)


def test_stage_duration_override(tmp_path):
    from sts_repro.stages.reference import run

    result = run(
        compose_reference(
            "reference.duration_s=8", f"paths.reference_dir={tmp_path}", "logging.enabled=false"
        )
    )
    ref = result["reference"]
    assert len(ref) == 8001 and ref.t[-1] == 8.0


def test_stage_with_a_bad_opensim_file_writes_nothing(tmp_path):
    from sts_repro.stages.reference import run
    from tests.test_reference_opensim import write_mot

    bad = write_mot(tmp_path / "bad.mot", endheader=False)
    out_dir = tmp_path / "out"
    cfg = compose_reference(
        "reference=opensim", f"reference.opensim.path={bad}", f"paths.reference_dir={out_dir}"
    )
    with pytest.raises(ReferenceDataError, match="no 'endheader'"):
        run(cfg)
    assert not out_dir.exists()


def test_load_reference_refuses_another_version_or_a_missing_key(tmp_path, default_reference):
    from sts_repro.reference.io import save_reference

    ref, meta = default_reference
    good = save_reference(tmp_path / "ref.npz", ref, json.loads(json.dumps(meta)))
    arrays = dict(np.load(good))
    other = tmp_path / "old.npz"
    np.savez(other, **{**arrays, "format_version": np.asarray(FORMAT_VERSION + 1)})
    with pytest.raises(ReferenceDataError, match=f"{other}: format_version {FORMAT_VERSION + 1}"):
        load_reference(other)
    missing = tmp_path / "noqd.npz"
    np.savez(missing, **{k: v for k, v in arrays.items() if k != "qd"})
    with pytest.raises(ReferenceDataError, match=f"{missing}: missing key 'qd'"):
        load_reference(missing)
    with pytest.raises(ReferenceDataError, match="no such reference file"):
        load_reference(tmp_path / "absent.npz")
