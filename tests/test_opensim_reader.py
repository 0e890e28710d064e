"""The OpenSim reader's settings, header and columns on written files whose every value
is known: the config node read into its settings, the units, the side, the signs, the
trunk by hand, a window half given and half detected."""

import numpy as np
import pytest

from sts_repro.reference.io import ReferenceDataError
from sts_repro.reference.opensim import (
    OpenSimSettings,
    RiseDetection,
    load_mot_kinematics,
    opensim_kinematics,
    read_mot,
)
from sts_repro.reference.processing import ProcessingSettings

from .test_reference_opensim import COLUMNS, write_mot

NODE = {
    "path": "recordings/sts.mot",
    "side": "left",
    "in_degrees": True,
    "signs": {"hip": 1, "knee": -1, "ankle": 1},
    "arms": "along_torso",
    "seated": "recorded",
    "seated_release_fraction": 0.2,
    "rise": 2,
    "window": {"start_s": 0.1, "end_s": None},
    "detect": {"onset_speed_deg_s": 5.0, "upright_knee_deg": 15.0, "upright_hip_deg": 25.0},
}


def test_settings_from_the_config_node():
    settings = OpenSimSettings.from_config(NODE)
    assert settings == OpenSimSettings(
        path=settings.path,
        side="left",
        in_degrees=True,
        signs=(1, -1, 1),
        start_s=0.1,
        end_s=None,
        detection=RiseDetection(5.0, 15.0, 25.0),
        arms="along_torso",
        seated="recorded",
        seated_release_fraction=0.2,
        rise="2",
    )
    assert str(settings.path) == "recordings/sts.mot"
    assert isinstance(settings.seated_release_fraction, float)


def test_the_defaults():
    settings = OpenSimSettings(path="x.mot")
    assert (settings.side, settings.in_degrees, settings.signs) == ("right", None, (1.0,) * 3)
    assert (settings.start_s, settings.end_s, settings.arms) == (None, None, "recorded")
    assert (settings.seated, settings.seated_release_fraction) == ("hold", 0.1)
    assert settings.rise == "auto"
    assert settings.detection == RiseDetection(10.0, 20.0, 20.0)


def test_each_column_by_hand(tmp_path):
    path = write_mot(tmp_path / "rise.mot")
    mot = read_mot(path)
    assert mot.columns == COLUMNS and mot.in_degrees is True
    assert mot.header["nrows"] == "121" and mot.first_data_line == 9
    t, q = load_mot_kinematics(path)
    np.testing.assert_array_equal(t, mot.column("time"))
    deg = np.rad2deg(q)
    for j, name in enumerate(("hip_flexion_r", "knee_angle_r", "ankle_angle_r")):
        np.testing.assert_allclose(deg[:, j], mot.column(name), atol=1e-9)
    # The trunk: -(pelvis_tilt + lumbar_extension) - (hip + ankle - knee).
    hip, knee, ankle = (mot.column(f"{c}_r") for c in ("hip_flexion", "knee_angle", "ankle_angle"))
    trunk = -(mot.column("pelvis_tilt") + mot.column("lumbar_extension")) - (hip + ankle - knee)
    np.testing.assert_allclose(deg[:, 3], trunk, atol=1e-9)
    # The left side is 1 deg above the right on every leg and arm column.
    _, left = load_mot_kinematics(path, side="left")
    np.testing.assert_allclose(np.rad2deg(left - q)[:, [0, 1, 2, 4, 5]], 1.0, atol=1e-9)
    # The left trunk: the same torso, its own legs: -(1 + 1 - 1) deg.
    np.testing.assert_allclose(np.rad2deg(left - q)[:, 3], -1.0, atol=1e-9)
    _, mean = load_mot_kinematics(path, side="mean")
    np.testing.assert_allclose(np.rad2deg(mean - q)[:, :3], 0.5, atol=1e-9)
    # Signs flip a leg column (and the trunk through it).
    _, flipped = load_mot_kinematics(path, signs=(1.0, -1.0, 1.0))
    np.testing.assert_allclose(flipped[:, 1], -q[:, 1], atol=1e-12)
    np.testing.assert_allclose(flipped[:, 3], q[:, 3] - 2 * q[:, 1], atol=1e-12)


def test_units_from_the_header_or_the_settings(tmp_path):
    radians = write_mot(tmp_path / "rad.mot", in_degrees=False)
    degrees = write_mot(tmp_path / "deg.mot")
    _, q_rad = load_mot_kinematics(radians)
    _, q_deg = load_mot_kinematics(degrees)
    np.testing.assert_allclose(q_rad, q_deg, atol=1e-7)
    # An override wins over the header: degrees read as radians are 180/pi too large.
    _, forced = load_mot_kinematics(degrees, in_degrees=False)
    np.testing.assert_allclose(forced[:, 0], np.rad2deg(q_deg[:, 0]), rtol=1e-9)
    _, forced = load_mot_kinematics(radians, in_degrees=True)
    np.testing.assert_allclose(forced[:, 0], np.deg2rad(q_rad[:, 0]), rtol=1e-9)


def _header(path, in_degrees_line):
    text = path.read_text().replace("inDegrees=yes", in_degrees_line)
    path.write_text(text)
    return path


def test_the_header_must_say_the_unit(tmp_path):
    path = _header(write_mot(tmp_path / "none.mot"), "")
    with pytest.raises(ReferenceDataError, match=r"none\.mot: header has no inDegrees line; set"):
        load_mot_kinematics(path)
    load_mot_kinematics(path, in_degrees=True)
    path = _header(write_mot(tmp_path / "odd.mot"), "inDegrees=maybe")
    with pytest.raises(
        ReferenceDataError, match=r"odd\.mot: inDegrees='maybe', expected yes or no"
    ):
        load_mot_kinematics(path)
    path = _header(write_mot(tmp_path / "caps.mot"), "InDegrees = NO ")
    assert read_mot(path).in_degrees is False


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"side": "both"}, r"reference\.opensim\.side='both': expected right, left or mean"),
        ({"signs": (1, 1)}, r"reference\.opensim\.signs must be three of \+1/-1"),
        ({"signs": (1, 2, 1)}, r"reference\.opensim\.signs must be three of \+1/-1"),
        ({"arms": "up"}, r"reference\.opensim\.arms='up': expected recorded or along_torso"),
    ],
)
def test_bad_settings_are_named(tmp_path, kwargs, message):
    path = write_mot(tmp_path / "rise.mot")
    with pytest.raises(ReferenceDataError, match=message):
        load_mot_kinematics(path, **kwargs)


def test_a_value_that_is_not_a_number_is_named(tmp_path):
    path = write_mot(tmp_path / "text.mot")
    lines = path.read_text().splitlines()
    fields = lines[20].split("\t")
    fields[3] = "n/a"
    lines[20] = "\t".join(fields)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(
        ReferenceDataError,
        match=r"text\.mot: line 21, column 'knee_angle_r': 'n/a' is not a number",
    ):
        read_mot(path)
    lines[20] = "\t".join(fields[:-1])
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ReferenceDataError, match=r"line 21 has 12 values, expected 13"):
        read_mot(path)


def test_files_without_names_rows_or_time(tmp_path):
    empty = tmp_path / "empty.mot"
    empty.write_text("inDegrees=yes\nendheader\n\n")
    with pytest.raises(ReferenceDataError, match=r"empty\.mot: no column names after 'endheader'"):
        read_mot(empty)
    empty.write_text("inDegrees=yes\nendheader\ntime\tknee_angle_r\n")
    with pytest.raises(ReferenceDataError, match=r"no data rows after the column names"):
        read_mot(empty)
    empty.write_text("inDegrees=yes\nendheader\nt\tknee_angle_r\n0\t1\n")
    with pytest.raises(ReferenceDataError, match=r"empty\.mot: missing column 'time'"):
        read_mot(empty)
    with pytest.raises(ReferenceDataError, match=r"missing\.mot: cannot read"):
        read_mot(tmp_path / "missing.mot")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"seated": "float"},
            r"reference\.opensim\.seated='float': expected one of hold, recorded",
        ),
        ({"seated_release_fraction": 0.0}, r"seated_release_fraction must lie in \(0, 1\), got 0"),
        ({"seated_release_fraction": 1.0}, r"seated_release_fraction must lie in \(0, 1\), got 1"),
    ],
)
def test_bad_seated_rules_are_named(tmp_path, kwargs, message):
    path = write_mot(tmp_path / "rise.mot")
    with pytest.raises(ReferenceDataError, match=message):
        opensim_kinematics(OpenSimSettings(path=path, **kwargs), ProcessingSettings())


def test_a_window_half_given_is_completed_by_detection(tmp_path):
    path = write_mot(tmp_path / "rise.mot")
    processing = ProcessingSettings(duration_s=2.0)
    _, detected = opensim_kinematics(OpenSimSettings(path=path), processing)
    _, given_start = opensim_kinematics(OpenSimSettings(path=path, start_s=0.05), processing)
    assert given_start == (0.05, detected[1])
    _, given_end = opensim_kinematics(OpenSimSettings(path=path, end_s=1.0), processing)
    assert given_end == (detected[0], 1.0)
    _, both = opensim_kinematics(
        OpenSimSettings(path=path, start_s=0.05, end_s=1.0, seated="recorded"), processing
    )
    assert both == (0.05, 1.0)


def test_the_rise_setting_reads_auto_all_and_a_number_from_one():
    from sts_repro.reference.opensim import rise_number

    assert rise_number(" AUTO ") == 1 and rise_number("all") is None
    assert rise_number("2") == 2 and rise_number(3) == 3
    for bad in ("0", "-1", "first", "1.5"):
        with pytest.raises(ReferenceDataError, match=r"reference\.opensim\.rise="):
            rise_number(bad)


def test_the_seated_hold_blends_by_hand_with_its_own_velocity_and_acceleration():
    # A recording that starts at 2 s (not 0) with a hip peak, the seat-off, at 2.8 s; the
    # release lasts release_fraction x the recording's 2 s.
    from sts_repro.reference.opensim import hold_seated_legs
    from sts_repro.reference.processing import ProcessedKinematics

    dt = 1e-3
    t = 2.0 + np.arange(2001) * dt
    w = 2.0
    q = np.zeros((len(t), 4))
    q[:, 0] = 1.2 * np.exp(-(((t - 2.8) / 0.3) ** 2))  # the hip, peak at 2.8 s
    q[:, 1] = 1.5 - 0.4 * np.sin(w * (t - 2.0))  # the knee, from 1.5 rad
    q[:, 2] = 0.2 + 0.1 * np.sin(w * (t - 2.0))
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    qd[:, 1], qdd[:, 1] = -0.4 * w * np.cos(w * (t - 2.0)), 0.4 * w**2 * np.sin(w * (t - 2.0))
    qd[:, 2], qdd[:, 2] = 0.1 * w * np.cos(w * (t - 2.0)), -0.1 * w**2 * np.sin(w * (t - 2.0))
    held = hold_seated_legs(ProcessedKinematics(t, q, qd, qdd), 0.25)
    knee = held.q[:, 1]
    seat_off, released = t <= 2.8, t >= 2.8 + 0.25 * 2.0
    assert np.allclose(knee[seat_off], 1.5, atol=1e-12)
    assert np.allclose(knee[released], q[released, 1], atol=1e-12)
    x = np.clip((t - 2.8) / 0.5, 0.0, 1.0)
    s = 10 * x**3 - 15 * x**4 + 6 * x**5  # minimum jerk, by hand
    assert np.allclose(knee, 1.5 + s * (q[:, 1] - 1.5), atol=1e-12)
    # Its velocity and acceleration are the derivatives of its angle (central differences;
    # the acceleration's kink at the release's start, where the jerk jumps, costs 0.05).
    inner = slice(1, -1)
    assert np.allclose(held.qd[inner, 1], np.gradient(knee, dt)[inner], atol=2e-4)
    assert np.allclose(held.qdd[inner, 1], np.gradient(held.qd[:, 1], dt)[inner], atol=0.1)
    assert np.abs(held.qdd[:, 1]).max() > 1.0  # the blend's acceleration is there to check
    # The trunk keeps its angle to the world: it takes + d knee - d ankle.
    change = (held.q[:, 1] - q[:, 1]) - (held.q[:, 2] - q[:, 2])
    assert np.allclose(held.q[:, 3], q[:, 3] + change, atol=1e-12)
