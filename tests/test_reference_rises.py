"""Every rise of a five-times-sit-to-stand file, each from a seated start, and the
refusal of a window that starts standing."""

import runpy
from pathlib import Path

import numpy as np
import pytest

from sts_repro.reference.io import ReferenceDataError
from sts_repro.reference.opensim import (
    OpenSimSettings,
    chosen_windows,
    opensim_kinematics,
    read_recording,
)
from sts_repro.reference.processing import ProcessingSettings
from sts_repro.reference.rises import RiseDetection, seated_samples

from .conftest import SHARED_DATA

RATE_HZ = 100.0
RISE_DURATIONS_S = (0.6, 0.9, 1.2, 0.75, 1.05)  # five rises, each a different length
SEATED_S, STANDING_S, SIT_DOWN_S = 0.5, 0.6, 0.8
COLUMNS = (
    "time", "pelvis_tilt", "lumbar_extension",
    "hip_flexion_r", "knee_angle_r", "ankle_angle_r",
    "hip_flexion_l", "knee_angle_l", "ankle_angle_l",
    "arm_flex_r", "elbow_flex_r", "arm_flex_l", "elbow_flex_l",
)  # fmt: skip


def rise_deg(s: np.ndarray) -> np.ndarray:
    """Hip 80 -> 100 -> 0, knee 90 -> 0, ankle 7 -> 15 -> 0 over ``s`` in [0, 1]; standing
    from ``s = 0.9``."""
    hip = 80 + 20 * np.sin(np.pi * np.clip(s / 0.6, 0, 1)) - 80 * np.clip((s - 0.3) / 0.6, 0, 1)
    knee = 90 * (1 - 0.5 * (1 - np.cos(np.pi * np.clip((s - 0.3) / 0.6, 0, 1))))
    ankle = 7 + 8 * np.sin(np.pi * np.clip(s / 0.7, 0, 1)) - 7 * np.clip((s - 0.35) / 0.55, 0, 1)
    return np.column_stack([hip, knee, ankle])


def lean_then_rise_deg(s: np.ndarray) -> np.ndarray:
    """A rise the plant's seat contradicts: the hip peaks (the phases' seat-off) at
    ``s = 0.15`` and then extends, while the knees stay flexed until ``s = 0.5``: the
    trunk straightens on the seat, and only then do the knees lift the hips off it."""
    seated = rise_deg(np.zeros(1))[0]
    peak = seated[0] + 20.0
    hip = np.where(
        s < 0.15,
        seated[0] + 20 * np.sin(np.pi * np.clip(s / 0.3, 0, 1)),
        peak * (1 - np.clip((s - 0.15) / 0.75, 0, 1)),
    )
    up = 0.5 * (1 - np.cos(np.pi * np.clip((s - 0.5) / 0.4, 0, 1)))
    return np.column_stack([hip, seated[1] * (1 - up), seated[2] * (1 - up)])


def five_rises_deg(planted: int | None = None):
    """Time (s), leg angles (deg) and the expected ``(start, end)`` of each rise: seated,
    rise, standing, then a smooth stand-to-sit back to the seated posture, five times;
    rise ``planted`` (1-based) is :func:`lean_then_rise_deg` instead."""
    seated = rise_deg(np.zeros(1))[0]
    parts, expected, t0 = [], [], 0.0

    def add(n: int, block: np.ndarray) -> None:
        nonlocal t0
        parts.append(block)
        t0 += n / RATE_HZ

    for k, duration in enumerate(RISE_DURATIONS_S):
        n = int(SEATED_S * RATE_HZ)
        add(n, np.repeat(seated[None], n, 0))
        n = int(duration * RATE_HZ)
        expected.append((t0, t0 + 0.9 * duration))
        shape = lean_then_rise_deg if planted == k + 1 else rise_deg
        add(n, shape(np.arange(n) / n))
        n = int(STANDING_S * RATE_HZ)
        add(n, np.zeros((n, 3)))
        if k < len(RISE_DURATIONS_S) - 1:
            n = int(SIT_DOWN_S * RATE_HZ)
            blend = 0.5 * (1 - np.cos(np.pi * np.arange(n) / n))
            add(n, blend[:, None] * seated[None])
    legs = np.vstack(parts)
    return np.arange(len(legs)) / RATE_HZ, legs, expected


def write_five_rises(
    path: Path, in_degrees: bool = True, planted: int | None = None
) -> tuple[Path, list[tuple[float, float]]]:
    """The five-rise file at ``path``, both sides (the left 1 deg more), the pelvis
    tilting and the lumbar spine flexing with the hip, the arms swinging forward."""
    t, legs, expected = five_rises_deg(planted)
    flexion = legs[:, 0] / 100.0  # 0 standing .. 1 at the hip's peak
    by_name = {
        "pelvis_tilt": -20.0 * flexion,
        "lumbar_extension": -10.0 * flexion - 5.0,
    }
    for side, offset in (("r", 0.0), ("l", 1.0)):
        for j, name in enumerate(("hip_flexion", "knee_angle", "ankle_angle")):
            by_name[f"{name}_{side}"] = legs[:, j] + offset
        by_name[f"arm_flex_{side}"] = 13.0 + 60.0 * flexion + offset
        by_name[f"elbow_flex_{side}"] = 20.0 + 10.0 * flexion + offset
    angles = np.column_stack([by_name[c] for c in COLUMNS[1:]])
    data = np.column_stack([t, angles if in_degrees else np.deg2rad(angles)])
    header = ["Coordinates", "version=1", f"nRows={len(t)}", f"nColumns={len(COLUMNS)}"]
    header += [f"inDegrees={'yes' if in_degrees else 'no'}", "endheader", "\t".join(COLUMNS)]
    lines = header + ["\t".join(f"{v:.8f}" for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n")
    return path, expected


@pytest.fixture(params=[True, False], ids=["degrees", "radians"])
def five_rises(request, tmp_path):
    name = "five_deg.mot" if request.param else "five_rad.mot"
    return write_five_rises(tmp_path / name, in_degrees=request.param)


def test_detection_finds_all_five_each_from_seated_to_standing(five_rises):
    path, expected = five_rises
    recording = read_recording(OpenSimSettings(path=path), ProcessingSettings())
    assert [r.number for r in recording.rises] == [1, 2, 3, 4, 5]
    rule = RiseDetection()
    seated = seated_samples(recording.t, recording.q_filtered, rule)
    for rise, (start, end) in zip(recording.rises, expected, strict=True):
        assert rise.start_s == pytest.approx(start, abs=0.08)  # the low-pass smears it
        assert rise.end_s == pytest.approx(end, abs=0.1)
        i_start, i_end = (np.searchsorted(recording.t, x) for x in rise.window_s)
        assert seated[i_start]
        assert rise.seated_deg["hip"] >= rule.seated_hip_min_deg
        assert rise.seated_deg["knee"] >= rule.seated_knee_min_deg
        standing = np.rad2deg(recording.q_filtered[i_end, :2])
        assert standing[0] < rule.upright_hip_deg and standing[1] < rule.upright_knee_deg
    durations = [r.duration_s for r in recording.rises]
    # Each as long as its rise, in the same order (the low-pass lengthens them a little).
    np.testing.assert_allclose(durations, 0.9 * np.array(RISE_DURATIONS_S), atol=0.15)
    assert np.argsort(durations).tolist() == np.argsort(RISE_DURATIONS_S).tolist()


def test_rise_k_picks_the_kth_and_all_picks_every_one(five_rises):
    path, _ = five_rises
    processing = ProcessingSettings(duration_s=2.0, rate_hz=100.0)
    recording = read_recording(OpenSimSettings(path=path), processing)
    for k in (1, 3, 5):
        settings = OpenSimSettings(path=path, rise=str(k))
        assert chosen_windows(settings, recording) == [(k, recording.rises[k - 1].window_s)]
        kin, window = opensim_kinematics(settings, processing)
        assert window == recording.rises[k - 1].window_s
        # The reference starts at the rise's seated posture (the low-passed hip).
        assert np.rad2deg(kin.q[0, 0]) == pytest.approx(recording.rises[k - 1].seated_deg["hip"])
    everything = chosen_windows(OpenSimSettings(path=path, rise="all"), recording)
    assert [number for number, _ in everything] == [1, 2, 3, 4, 5]
    auto = chosen_windows(OpenSimSettings(path=path), recording)
    assert auto == everything[:1]
    with pytest.raises(ReferenceDataError, match=r"rise=6: .* has 5 rise"):
        chosen_windows(OpenSimSettings(path=path, rise="6"), recording)
    with pytest.raises(ReferenceDataError, match="expected auto, all or a rise number"):
        read_recording(OpenSimSettings(path=path, rise="first"), processing)


def test_a_window_that_starts_standing_is_refused_naming_its_angles(tmp_path):
    path, expected = write_five_rises(tmp_path / "five.mot", in_degrees=True)
    standing_s = expected[0][1] + 0.3  # between the first rise's end and the sit-down
    settings = OpenSimSettings(path=path, start_s=standing_s, end_s=expected[1][1])
    with pytest.raises(ReferenceDataError) as error:
        opensim_kinematics(settings, ProcessingSettings(duration_s=2.0, rate_hz=100.0))
    message = str(error.value)
    assert "\n" not in message
    assert f"{path}: the window starts at {standing_s:g} s, not seated" in message
    assert "hip 0.0, knee 0.0, ankle 0.0" in message
    # A window that starts seated is built.
    seated = OpenSimSettings(path=path, start_s=expected[1][0] - 0.1, end_s=expected[1][1])
    kin, _ = opensim_kinematics(seated, ProcessingSettings(duration_s=2.0, rate_hz=100.0))
    assert np.rad2deg(kin.q[0, 1]) > RiseDetection().seated_knee_min_deg


SHARED_MOT = SHARED_DATA / "STS1_first_rise.mot"


@pytest.mark.skipif(not SHARED_MOT.is_file(), reason=f"recording absent: {SHARED_MOT}")
def test_the_recorded_rise_five_times_gives_five_rises_each_seated(tmp_path):
    """examples/five_times_sit_to_stand.py: the shared recording's rise five times, each
    sit-down its rise backwards, so it lands leaning forward (the hip's peak while the
    knee rests flexed): no rise may start there."""
    example = Path(__file__).resolve().parents[1] / "examples" / "five_times_sit_to_stand.py"
    script = runpy.run_path(str(example))
    path = tmp_path / "five.mot"
    script["main"](str(SHARED_MOT), str(path))
    recording = read_recording(OpenSimSettings(path=path), ProcessingSettings())
    assert len(recording.rises) == 5
    first = read_recording(OpenSimSettings(path=SHARED_MOT), ProcessingSettings()).rises[0]
    for rise, duration in zip(recording.rises, script["RISE_DURATIONS_S"], strict=True):
        # Each starts at the recording's seated posture, not at the landing's lean.
        for joint in ("hip", "knee", "ankle"):
            assert rise.seated_deg[joint] == pytest.approx(first.seated_deg[joint], abs=1.0)
        assert rise.duration_s == pytest.approx(duration, abs=0.1)


def test_the_seated_hold_never_holds_a_standing_knee():
    """Holding knee and ankle at a first sample taken standing would keep a straight knee
    under a flexing hip: refused, naming the knee; a seated first sample is held."""
    from sts_repro.reference.opensim import hold_seated_legs
    from sts_repro.reference.processing import ProcessedKinematics

    t = np.linspace(0.0, 1.0, 101)
    standing = np.deg2rad(np.column_stack([90 * np.sin(np.pi * t), 5.1 + 0 * t, 0 * t, 0 * t]))
    zeros = np.zeros_like(standing)
    kin = ProcessedKinematics(t, standing, zeros, zeros)
    with pytest.raises(ReferenceDataError, match=r"would hold a standing knee \(5.1 deg"):
        hold_seated_legs(kin, 0.1, RiseDetection().seated_knee_min_deg)
    seated = standing.copy()
    seated[:, 1] = np.deg2rad(90.0)
    held = hold_seated_legs(ProcessedKinematics(t, seated, zeros, zeros), 0.1, 60.0)
    assert np.rad2deg(held.q[0, 1]) == pytest.approx(90.0)
