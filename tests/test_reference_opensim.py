"""The OpenSim .mot reader: a real recording, files written here, and each kind of bad file."""

from pathlib import Path

import numpy as np
import pytest

from sts_repro.reference.io import ReferenceDataError
from sts_repro.reference.opensim import (
    OpenSimSettings,
    load_mot_kinematics,
    opensim_kinematics,
    read_mot,
    read_recording,
)
from sts_repro.reference.processing import ProcessingSettings
from sts_repro.reference.rises import detect_rises

RECORDING = Path(__file__).resolve().parents[2] / "shared" / "data" / "opensim"
RECORDING_MOT = RECORDING / "STS1_first_rise.mot"

COLUMNS = (
    "time",
    "pelvis_tilt",
    "hip_flexion_r",
    "knee_angle_r",
    "ankle_angle_r",
    "hip_flexion_l",
    "knee_angle_l",
    "ankle_angle_l",
    "lumbar_extension",
    "arm_flex_r",
    "elbow_flex_r",
    "arm_flex_l",
    "elbow_flex_l",
)


def sts_angles_deg(t: np.ndarray) -> np.ndarray:
    """A smooth rise over ``t`` (s): hip 80 -> 100 -> 0, knee 90 -> 0, ankle 7 -> 15 -> 0."""
    s = (t - t[0]) / (t[-1] - t[0])
    hip = 80 + 20 * np.sin(np.pi * np.clip(s / 0.6, 0, 1)) - 80 * np.clip((s - 0.3) / 0.6, 0, 1)
    knee = 90 * (1 - 0.5 * (1 - np.cos(np.pi * np.clip((s - 0.3) / 0.6, 0, 1))))
    ankle = 7 + 8 * np.sin(np.pi * np.clip(s / 0.7, 0, 1)) - 7 * np.clip((s - 0.35) / 0.55, 0, 1)
    return np.column_stack([hip, knee, ankle])


def write_mot(
    path: Path,
    n: int = 121,
    rate_hz: float = 100.0,
    in_degrees: bool = True,
    sep: str = "\t",
    columns=COLUMNS,
    endheader: bool = True,
    edit=None,
) -> Path:
    """Write an OpenSim-style .mot with a rise in both legs; ``edit(data)`` may spoil it."""
    t = np.arange(n) / rate_hz
    ang = sts_angles_deg(t)
    if not in_degrees:
        ang = np.deg2rad(ang)
    # The pelvis tilts forward by 20 deg and back, the lumbar spine flexes by 10 and back.
    bump = np.sin(np.pi * (t - t[0]) / (t[-1] - t[0]))
    by_name = {"time": t, "pelvis_tilt": -20.0 * bump, "lumbar_extension": -10.0 * bump - 5.0}
    if not in_degrees:
        by_name = {k: v if k == "time" else np.deg2rad(v) for k, v in by_name.items()}

    def to_unit(deg):
        return deg if in_degrees else np.deg2rad(deg)

    for side, offset in (("r", 0.0), ("l", 1.0 if in_degrees else np.deg2rad(1.0))):
        by_name[f"hip_flexion_{side}"] = ang[:, 0] + offset
        by_name[f"knee_angle_{side}"] = ang[:, 1] + offset
        by_name[f"ankle_angle_{side}"] = ang[:, 2] + offset
        # The arm swings forward 90 deg and back, the elbow flexes 10 deg more.
        by_name[f"arm_flex_{side}"] = to_unit(13.0 + 90.0 * bump) + offset
        by_name[f"elbow_flex_{side}"] = to_unit(20.0 + 10.0 * bump) + offset
    data = np.column_stack([by_name[c] for c in columns])
    if edit is not None:
        edit(data)
    lines = [
        "Coordinates",
        "version=1",
        f"nRows={n}",
        f"nColumns={len(columns)}",
        f"inDegrees={'yes' if in_degrees else 'no'}",
        "",
    ]
    if endheader:
        lines.append("endheader")
    lines.append(sep.join(columns))
    lines += [sep.join(f"{v:.8f}" for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.skipif(not RECORDING_MOT.is_file(), reason=f"recording absent: {RECORDING_MOT}")
def test_reads_the_real_recording():
    mot = read_mot(RECORDING_MOT)
    assert mot.in_degrees is True and mot.data.shape == (131, 36)
    t, q = load_mot_kinematics(RECORDING_MOT, side="right")
    deg = np.rad2deg(q)
    # Landmarks of docs/reproduction-notes.md beside the recording (right side); the trunk
    # is the lumbar flexion giving the plant's torso the recorded 16.6 deg forward of vertical.
    np.testing.assert_allclose(deg[0, :4], [77.1, 92.3, 7.3, 24.4], atol=0.1)
    # The arms: arm_flex_r and elbow_flex_r as recorded, positive forward / flexed.
    arms = [mot.columns.index(c) for c in ("arm_flex_r", "elbow_flex_r")]
    np.testing.assert_allclose(deg[:, 4:], mot.data[:, arms], atol=1e-9)
    assert deg[0, 4] == pytest.approx(13.0, abs=1.0) and deg[:, 4].max() > 100.0
    assert deg[0, 0] + deg[0, 2] - deg[0, 1] + deg[0, 3] == pytest.approx(16.6, abs=0.05)
    assert abs(deg[:, 0].max() - 101.9) < 0.5 and abs(t[np.argmax(deg[:, 0])] - 0.38) < 0.03
    kin, window = opensim_kinematics(OpenSimSettings(path=RECORDING_MOT), ProcessingSettings())
    # Detected: one rise; the hip already flexes at t=0, so it starts at the first sample
    # (seated); it ends at the first upright minimum, 0.96 s (as before every rise of a
    # file was detected).
    recording = read_recording(OpenSimSettings(path=RECORDING_MOT), ProcessingSettings())
    assert len(recording.rises) == 1 and recording.rises[0].window_s == window
    assert window == (0.0, pytest.approx(0.96, abs=1e-9))
    assert kin.q.shape == (10001, 6)
    assert np.rad2deg(kin.q[-1, :2]).max() < 10.0


def test_reads_a_written_file_in_degrees_and_radians(tmp_path):
    deg_file = write_mot(tmp_path / "deg.mot")
    rad_file = write_mot(tmp_path / "rad.mot", in_degrees=False, sep="   ")
    t1, q1 = load_mot_kinematics(deg_file)
    t2, q2 = load_mot_kinematics(rad_file)
    np.testing.assert_allclose(t1, t2)
    np.testing.assert_allclose(q1, q2, atol=1e-7)
    np.testing.assert_allclose(np.rad2deg(q1[:, :3]), sts_angles_deg(t1), atol=1e-6)
    # Left side is offset by 1 deg in the file; "mean" averages the two.
    _, q_left = load_mot_kinematics(deg_file, side="left")
    _, q_mean = load_mot_kinematics(deg_file, side="mean")
    np.testing.assert_allclose(np.rad2deg(q_left - q1)[:, :3], 1.0, atol=1e-6)
    np.testing.assert_allclose(np.rad2deg(q_mean - q1)[:, :3], 0.5, atol=1e-6)
    # Sign map, and a header override of inDegrees.
    _, q_neg = load_mot_kinematics(deg_file, signs=(1, -1, 1))
    np.testing.assert_allclose(q_neg[:, 1], -q1[:, 1])
    _, q_forced = load_mot_kinematics(rad_file, in_degrees=False)
    np.testing.assert_allclose(q_forced, q2)


def test_detects_the_rise_window_of_a_written_file(tmp_path):
    # A quiet second at each end around the rise of write_mot.
    n_rise, rate = 121, 100.0
    path = write_mot(tmp_path / "rise.mot", n=n_rise)
    t, q = load_mot_kinematics(path)
    pad = int(rate)
    q_full = np.vstack([np.repeat(q[:1], pad, 0), q, np.repeat(q[-1:], pad, 0)])
    t_full = np.arange(q_full.shape[0]) / rate
    (rise,) = detect_rises(t_full, q_full)
    start, end = rise.window_s
    assert abs(start - 1.0) < 0.05  # the rise starts after the first quiet second
    assert abs(end - (1.0 + 0.9 * t[-1])) < 0.1  # and ends where hip and knee reach 0


def test_the_trunk_keeps_the_recorded_torso_angle_to_the_world(tmp_path):
    """OpenSim's pelvis_tilt and lumbar_extension tip the body backwards when positive;
    the trunk column is the plant's lumbar flexion that leans the torso forward of
    vertical by -(pelvis_tilt + lumbar_extension) on the plant's flat-footed pelvis,
    which leans forward by hip + ankle - knee."""
    path = write_mot(tmp_path / "trunk.mot")
    t, q = load_mot_kinematics(path)
    mot = read_mot(path)
    deg = np.rad2deg(q)
    torso_forward = -(mot.column("pelvis_tilt") + mot.column("lumbar_extension"))
    plant_torso = deg[:, 0] + deg[:, 2] - deg[:, 1] + deg[:, 3]
    np.testing.assert_allclose(plant_torso, torso_forward, atol=1e-9)
    # Read in radians the same.
    _, q_rad = load_mot_kinematics(write_mot(tmp_path / "trunk_rad.mot", in_degrees=False))
    np.testing.assert_allclose(q_rad, q, atol=1e-7)


@pytest.mark.parametrize("column", ["lumbar_extension", "pelvis_tilt"])
def test_a_recording_without_a_trunk_column_is_refused_naming_it(tmp_path, column):
    path = write_mot(tmp_path / "no_trunk.mot", columns=tuple(c for c in COLUMNS if c != column))
    with pytest.raises(ReferenceDataError) as err:
        opensim_kinematics(OpenSimSettings(path=path), ProcessingSettings())
    message = str(err.value)
    assert "\n" not in message and str(path) in message
    assert f"missing column {column!r}" in message


BAD_FILES = {
    "no endheader": (dict(endheader=False), "no 'endheader'"),
    "missing column": (
        dict(columns=tuple(c for c in COLUMNS if c != "knee_angle_r")),
        "missing column 'knee_angle_r'",
    ),
    "NaN": (
        dict(edit=lambda d: d.__setitem__((40, COLUMNS.index("ankle_angle_r")), np.nan)),
        "nan in column 'ankle_angle_r' at line 49 (data row 41)",
    ),
    "time not increasing": (
        dict(edit=lambda d: d.__setitem__((30, 0), d[29, 0])),
        "time is not strictly increasing at line 39",
    ),
    "too short": (dict(n=12), "too short for the 6 Hz order-4 low-pass: 12 samples, at least"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_file_gives_one_line_error(tmp_path, case):
    kwargs, expected = BAD_FILES[case]
    path = write_mot(tmp_path / "bad.mot", **kwargs)
    with pytest.raises(ReferenceDataError) as err:
        opensim_kinematics(OpenSimSettings(path=path), ProcessingSettings())
    message = str(err.value)
    assert "\n" not in message
    assert str(path) in message
    assert expected in message


def test_too_short_names_the_samples_needed(tmp_path):
    from scipy import signal

    from sts_repro.reference.processing import lowpass_sos, min_samples_for_filter

    sos = lowpass_sos(6.0, 4, 100.0)
    need = min_samples_for_filter(sos)
    x = np.zeros((need, 3))
    signal.sosfiltfilt(sos, x, axis=0)  # scipy accepts exactly this many
    with pytest.raises(ValueError):
        signal.sosfiltfilt(sos, x[:-1], axis=0)  # and refuses one fewer
    path = write_mot(tmp_path / "short.mot", n=need - 1)
    with pytest.raises(ReferenceDataError, match=f"{need - 1} samples, at least {need} needed"):
        opensim_kinematics(OpenSimSettings(path=path), ProcessingSettings())


def test_the_arms_are_read_per_side_or_held_along_the_torso_by_choice(tmp_path):
    path = write_mot(tmp_path / "arms.mot")
    mot = read_mot(path)
    _, q = load_mot_kinematics(path)
    np.testing.assert_allclose(np.rad2deg(q[:, 4]), mot.column("arm_flex_r"), atol=1e-9)
    np.testing.assert_allclose(np.rad2deg(q[:, 5]), mot.column("elbow_flex_r"), atol=1e-9)
    _, q_mean = load_mot_kinematics(path, side="mean")
    np.testing.assert_allclose(np.rad2deg(q_mean - q)[:, 4:], 0.5, atol=1e-6)
    _, q_along = load_mot_kinematics(path, arms="along_torso")
    assert np.all(q_along[:, 4:] == 0.0)
    np.testing.assert_array_equal(q_along[:, :4], q[:, :4])


@pytest.mark.parametrize("column", ["arm_flex_r", "elbow_flex_r"])
def test_a_recording_without_an_arm_column_is_refused_naming_it(tmp_path, column):
    path = write_mot(tmp_path / "no_arm.mot", columns=tuple(c for c in COLUMNS if c != column))
    with pytest.raises(ReferenceDataError) as err:
        opensim_kinematics(OpenSimSettings(path=path), ProcessingSettings())
    message = str(err.value)
    assert "\n" not in message and str(path) in message
    assert f"missing column {column!r}" in message
    # The documented fallback the user may choose instead.
    kin, _ = opensim_kinematics(
        OpenSimSettings(path=path, arms="along_torso"), ProcessingSettings()
    )
    assert np.all(kin.q[:, 4:] == 0.0)


def test_holding_the_seated_legs_keeps_knee_and_ankle_until_seat_off(tmp_path):
    """Knee and ankle at their first sample up to the hip peak, the recording's from the
    release's end, smooth in between; the torso keeps its angle to the world."""
    path = write_mot(tmp_path / "rise.mot")
    recorded, _ = opensim_kinematics(
        OpenSimSettings(path=path, seated="recorded"), ProcessingSettings()
    )
    held, _ = opensim_kinematics(OpenSimSettings(path=path), ProcessingSettings())
    i_so = int(np.argmax(held.q[:, 0]))
    release = i_so + int(0.1 * (len(held.t) - 1)) + 1
    np.testing.assert_allclose(held.q[: i_so + 1, 1:3] - recorded.q[0, 1:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(held.qd[: i_so + 1, 1:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(held.q[release:], recorded.q[release:], atol=1e-12)
    # A control: the recording's knee and ankle do move before seat-off.
    assert np.abs(recorded.q[: i_so + 1, 1:3] - recorded.q[0, 1:3]).max() > np.deg2rad(1.0)

    def torso(k):
        return k.q[:, 0] + k.q[:, 2] - k.q[:, 1] + k.q[:, 3]

    np.testing.assert_allclose(torso(held), torso(recorded), atol=1e-12)
    # Velocity and acceleration are the held angle's derivatives (no jump at the release).
    dt = held.t[1] - held.t[0]
    for j in (1, 2, 3):
        np.testing.assert_allclose(np.gradient(held.q[:, j], dt), held.qd[:, j], atol=2e-3)
        np.testing.assert_allclose(np.gradient(held.qd[:, j], dt), held.qdd[:, j], atol=5e-2)
