"""The reference's processing and phases on known signals: the Butterworth magnitude at
its cutoff, the time map and chain rule of the resampling on a cubic (which a not-a-knot
spline reproduces exactly), the band power of two tones, and the phase events of a
piecewise-linear motion whose events fall on known samples."""

import math

import numpy as np
import pytest
from scipy import signal

from sts_repro.reference.io import ReferenceDataError
from sts_repro.reference.phases import (
    PhaseEvents,
    PhaseRule,
    detect_phase_events,
    label_phases,
)
from sts_repro.reference.processing import (
    ProcessingSettings,
    band_power_ratio_db,
    lowpass_sos,
    lowpass_zero_phase,
    min_samples_for_filter,
    process_kinematics,
    resample_window,
    uniform_rate_hz,
)

# ---------------------------------------------------------------------------- settings

PAPER = {"cutoff_hz": 6.0, "filter_order": 4, "duration_s": 10.0, "rate_hz": 1000.0}


def test_settings_default_to_the_papers():
    assert ProcessingSettings() == ProcessingSettings.from_config(PAPER)
    settings = ProcessingSettings.from_config({**PAPER, "filter_order": 2, "rate_hz": 500.0})
    assert (settings.cutoff_hz, settings.filter_order) == (6.0, 2)
    assert (settings.duration_s, settings.rate_hz) == (10.0, 500.0)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("cutoff_hz", 0.0, r"reference\.cutoff_hz must be positive"),
        ("duration_s", -1.0, r"reference\.duration_s must be positive"),
        ("rate_hz", 0.0, r"reference\.rate_hz must be positive"),
        ("filter_order", 0, r"reference\.filter_order must be at least 1"),
        ("duration_s", 10.0005, r"a whole number of samples"),
    ],
)
def test_bad_settings_name_their_key(key, value, message):
    with pytest.raises(ReferenceDataError, match=message):
        ProcessingSettings.from_config({**PAPER, key: value})
    ProcessingSettings.from_config({**PAPER, "filter_order": 1, "duration_s": 10.001})


# ---------------------------------------------------------------------------- filter


def digital_butterworth_power(f_hz, cutoff_hz, order, rate_hz):
    """|H|^2 of the bilinear-transform Butterworth low-pass, by hand: the analogue
    1 / (1 + (f / f_c)^(2n)) with each frequency prewarped, tan(pi f / rate)."""
    ratio = np.tan(np.pi * np.asarray(f_hz) / rate_hz) / np.tan(np.pi * cutoff_hz / rate_hz)
    return 1.0 / (1.0 + ratio ** (2 * order))


def test_butterworth_magnitude_by_hand():
    # 1/2 at the cutoff whatever the order; the roll-off by the order, at 100 Hz sampling.
    frequencies = [0.0, 3.0, 6.0, 12.0, 30.0]
    _, h = signal.sosfreqz(lowpass_sos(6.0, 4, 100.0), worN=frequencies, fs=100.0)
    np.testing.assert_allclose(np.abs(h[:4]) ** 2, [1.0, 0.99637758, 0.5, 0.00289543], rtol=1e-6)
    expected = digital_butterworth_power(frequencies[:4], 6.0, 4, 100.0)
    np.testing.assert_allclose(np.abs(h[:4]) ** 2, expected, rtol=1e-9, atol=1e-15)
    _, h = signal.sosfreqz(lowpass_sos(6.0, 2, 200.0), worN=frequencies, fs=200.0)
    expected = digital_butterworth_power(frequencies, 6.0, 2, 200.0)
    np.testing.assert_allclose(np.abs(h) ** 2, expected, rtol=1e-9, atol=1e-15)


def test_zero_phase_filter_halves_a_tone_at_the_cutoff():
    # Forwards and backwards: |H|^2 = 1/2 at the cutoff, no lag.
    rate = 100.0
    t = np.arange(2000) / rate
    tone = np.sin(2 * np.pi * 6.0 * t)
    out = lowpass_zero_phase(np.column_stack([tone, 2 * tone]), rate, 6.0, 4)
    inner = slice(500, 1500)
    np.testing.assert_allclose(out[inner, 0], 0.5 * tone[inner], atol=2e-3)
    np.testing.assert_allclose(out[inner, 1], tone[inner], atol=4e-3)


def test_cutoff_at_or_above_nyquist_is_refused():
    with pytest.raises(ReferenceDataError, match=r"cutoff 50 Hz is not below the Nyquist"):
        lowpass_sos(50.0, 4, 100.0)
    with pytest.raises(ReferenceDataError, match=r"Nyquist frequency 25 Hz of data sampled at 50"):
        lowpass_sos(30.0, 4, 50.0)
    lowpass_sos(49.9, 4, 100.0)


@pytest.mark.parametrize("order", [1, 2, 4, 5])
def test_the_fewest_samples_are_scipys(order):
    sos = lowpass_sos(6.0, order, 100.0)
    need = min_samples_for_filter(sos)
    signal.sosfiltfilt(sos, np.zeros(need))
    with pytest.raises(ValueError):
        signal.sosfiltfilt(sos, np.zeros(need - 1))
    with pytest.raises(
        ReferenceDataError, match=rf"x: too short .* {need - 1} samples, at least {need} needed"
    ):
        lowpass_zero_phase(np.zeros((need - 1, 2)), 100.0, 6.0, order, where="x")
    assert lowpass_zero_phase(np.ones((need, 2)), 100.0, 6.0, order).shape == (need, 2)


def test_uniform_rate_and_its_tolerance():
    t = np.arange(11) * 0.01
    assert uniform_rate_hz(t) == pytest.approx(100.0, rel=1e-12)
    jitter = t.copy()
    jitter[5] += 0.5e-3 * 0.01  # half the tolerance
    assert uniform_rate_hz(jitter) == pytest.approx(100.0, rel=1e-3)
    jitter[5] += 1e-3 * 0.01  # beyond it
    with pytest.raises(ReferenceDataError, match=r"run\.mot: time steps are not uniform"):
        uniform_rate_hz(jitter, "run.mot")
    assert uniform_rate_hz(jitter, rel_tol=0.01) == pytest.approx(100.0, rel=1e-3)


# ---------------------------------------------------------------------------- resampling


def cubic(t):
    """A cubic and its derivatives: a not-a-knot spline reproduces it exactly."""
    return 1.0 + 2.0 * t - 0.5 * t**2 + 0.25 * t**3, 2.0 - t + 0.75 * t**2, -1.0 + 1.5 * t


def test_resampling_maps_the_window_and_scales_the_derivatives():
    t_raw = np.arange(41) * 0.05  # 0..2 s at 20 Hz
    q_raw = np.column_stack([cubic(t_raw)[0], -cubic(t_raw)[0]])
    kin = resample_window(t_raw, q_raw, 0.5, 1.5, 4.0, 10.0)
    # 4 s at 10 Hz inclusive; t' = 4 (t - 0.5) / 1: raw seconds per normalised 0.25.
    assert kin.t.shape == (41,) and kin.t[0] == 0.0 and kin.t[-1] == 4.0
    np.testing.assert_allclose(np.diff(kin.t), 0.1, rtol=1e-12)
    src = 0.5 + 0.25 * kin.t
    q, qd, qdd = cubic(src)
    np.testing.assert_allclose(kin.q[:, 0], q, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(kin.qd[:, 0], 0.25 * qd, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(kin.qdd[:, 0], 0.25**2 * qdd, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(kin.q[:, 1], -q, rtol=1e-12, atol=1e-12)


def test_the_window_may_span_the_whole_record_and_no_more():
    t_raw = np.arange(21) * 0.1
    q_raw = cubic(t_raw)[0][:, None]
    kin = resample_window(t_raw, q_raw, 0.0, 2.0, 2.0, 5.0)
    np.testing.assert_allclose(kin.q[:, 0], cubic(kin.t)[0], rtol=1e-12)
    for start, end in ((-0.01, 1.0), (0.5, 2.01), (1.0, 1.0), (1.5, 1.0)):
        with pytest.raises(ReferenceDataError, match=r"rec: rise window \[.*\] s is not inside"):
            resample_window(t_raw, q_raw, start, end, 2.0, 5.0, where="rec")


def test_processing_filters_then_cuts_the_window():
    rate = 100.0
    t_raw = np.arange(301) / rate
    q_raw = np.column_stack([np.sin(2 * np.pi * 0.5 * t_raw), np.cos(2 * np.pi * 0.5 * t_raw)])
    q_raw[:, 0] += 0.1 * np.sin(2 * np.pi * 30.0 * t_raw)  # noise the filter removes
    settings = ProcessingSettings(cutoff_hz=6.0, filter_order=4, duration_s=2.0, rate_hz=50.0)
    filtered = lowpass_zero_phase(q_raw, rate, 6.0, 4)
    seen = {}

    def rule(t, q):
        seen["q"] = q
        return 0.5, 2.5

    kin, window = process_kinematics(t_raw, q_raw, settings, rule)
    assert window == (0.5, 2.5)
    np.testing.assert_array_equal(seen["q"], filtered)  # the rule sees the filtered angles
    expected = resample_window(t_raw, filtered, 0.5, 2.5, 2.0, 50.0)
    np.testing.assert_array_equal(kin.q, expected.q)
    np.testing.assert_array_equal(kin.qdd, expected.qdd)
    # The whole record without a window; a fixed window as given.
    kin, window = process_kinematics(t_raw, q_raw, settings)
    assert window == (0.0, 3.0) and isinstance(window[0], float)
    np.testing.assert_allclose(kin.q[-1], filtered[-1], atol=1e-12)
    kin, window = process_kinematics(t_raw, q_raw, settings, (1, 2))
    assert window == (1.0, 2.0)
    np.testing.assert_allclose(kin.q[0], resample_window(t_raw, filtered, 1, 2, 2, 50).q[0])


def test_processing_names_the_input_in_its_errors():
    t_raw = np.arange(10) / 100.0
    with pytest.raises(ReferenceDataError, match=r"^trial\.mot: too short"):
        process_kinematics(t_raw, np.zeros((10, 2)), ProcessingSettings(), where="trial.mot")
    t_raw = np.r_[np.arange(50), 60] / 100.0
    with pytest.raises(ReferenceDataError, match=r"^trial\.mot: time steps"):
        process_kinematics(t_raw, np.zeros((51, 2)), ProcessingSettings(), where="trial.mot")
    t_raw = np.arange(200) / 100.0
    with pytest.raises(ReferenceDataError, match=r"^trial\.mot: rise window"):
        process_kinematics(
            t_raw, np.zeros((200, 2)), ProcessingSettings(), (0.0, 5.0), where="trial.mot"
        )


# ---------------------------------------------------------------------------- band power


def test_band_power_of_two_tones():
    # 2 Hz of amplitude 1 and 50 Hz of amplitude 0.1 over a whole number of periods
    # (both ends zero: the line removed is nothing): 0.01 / 1.01 of the power above 10 Hz.
    rate = 1000.0
    t = np.arange(1000) / rate
    x = np.sin(2 * np.pi * 2.0 * t) + 0.1 * np.sin(2 * np.pi * 50.0 * t)
    expected_db = 10 * math.log10(0.01 / 1.01)
    assert band_power_ratio_db(x, rate, 10.0)[0] == pytest.approx(expected_db, abs=0.05)
    # A straight line added (a drift, or the ends of a rise) does not leak into the band.
    drift = x + 3.0 * t - 1.0
    assert band_power_ratio_db(drift, rate, 10.0)[0] == pytest.approx(expected_db, abs=0.05)
    # Per column; the tones' split moves with the band edge.
    both = band_power_ratio_db(np.column_stack([x, 0.1 * x]), rate, 60.0)
    assert both.shape == (2,) and both[0] == pytest.approx(both[1], abs=1e-9)
    assert both[0] < -40.0
    assert band_power_ratio_db(x, rate, 1.0)[0] == pytest.approx(0.0, abs=1e-3)


def test_band_power_of_a_straight_line_is_minus_infinity():
    ratio = band_power_ratio_db(np.linspace(0.0, 1.0, 100), 100.0, 10.0)
    assert ratio.shape == (1,) and ratio[0] == -np.inf


# ---------------------------------------------------------------------------- phases


def planted_motion(n=101):
    """Integer-valued angles: the hip rises from 20 to its peak 40 at sample 40 and extends
    to 0 at sample 80; the knee holds 20 until 40 and extends to 0 at 60, then flexes
    again at the end (the running minimum keeps it extended). The hip's speed is planted:
    exactly 5 % of its peak at 25, above it from 26."""
    i = np.arange(n, dtype=float)
    hip = np.select([i < 20, i <= 40, i <= 80], [20.0, i, 80.0 - i], 0.0)
    knee = np.select([i <= 40, i <= 60], [20.0, 60.0 - i], 0.0)
    knee[95:] = 5.0
    q = np.column_stack([hip, knee, np.zeros(n)])
    qd = np.zeros((n, 3))
    qd[25, 0], qd[26, 0], qd[30, 0] = 0.05, 0.06, 1.0
    qd[60, 0] = 9.0  # after seat-off: not the rise's peak
    qd[:, 1] = 100.0  # the knee's speed is not used
    return q, qd


def test_phase_events_fall_on_the_planted_samples():
    q, qd = planted_motion()
    events = detect_phase_events(q, qd, PhaseRule())
    # Seat-off at the hip's peak; onset the first sample above 5 % of the peak rate;
    # Stand where the knee has done exactly half of its extension (50); Final Stand where
    # the hip has done exactly 95 % of its own (38 of 40: sample 78).
    assert events == PhaseEvents(seat_off=40, starts=(0, 26, 40, 50, 78))
    labels = label_phases(events, len(q))
    assert labels.dtype == np.int64
    expected = np.repeat([0, 1, 2, 3, 4], [26, 14, 10, 28, 23])
    np.testing.assert_array_equal(labels, expected)


def test_phase_fractions_move_the_events():
    q, qd = planted_motion()
    rule = PhaseRule(onset_fraction=0.055, mid_fraction=0.25, final_fraction=0.5)
    events = detect_phase_events(q, qd, rule)
    # The knee's quarter at 45; both half-way: the hip's half at 60.
    assert events.starts == (0, 26, 40, 45, 60)
    rule = PhaseRule(onset_fraction=0.04, mid_fraction=0.9, final_fraction=0.95)
    assert detect_phase_events(q, qd, rule).starts == (0, 25, 40, 58, 78)


def test_a_given_seat_off_replaces_the_hip_peak():
    q, qd = planted_motion()
    events = detect_phase_events(q, qd, PhaseRule(), seat_off_index=30)
    # From 30 the knee (20) still extends to 0: half of it at sample 50; the hip (30) to
    # 0: 95 % at 78.5, the first sample 79 (the knee is done by then).
    assert events.seat_off == 30
    assert events.starts == (0, 26, 30, 50, 79)


def test_a_rise_without_hip_speed_starts_at_seat_off():
    q, qd = planted_motion()
    qd[:, 0] = 0.0
    assert detect_phase_events(q, qd).starts[1] == 40


@pytest.mark.parametrize("seat_off", [0, 100])
def test_seat_off_at_an_end_is_refused(seat_off):
    q, qd = planted_motion()
    with pytest.raises(ReferenceDataError, match=rf"seat-off at sample {seat_off} is not inside"):
        detect_phase_events(q, qd, seat_off_index=seat_off)
    assert detect_phase_events(q, qd, seat_off_index=1).seat_off == 1
    assert detect_phase_events(q, qd, seat_off_index=55).seat_off == 55


@pytest.mark.parametrize(("column", "name"), [(1, "knee"), (0, "hip")])
def test_a_joint_that_does_not_extend_is_refused(column, name):
    q, qd = planted_motion()
    q[40:, column] = q[40, column]
    if column == 0:
        q[40, 0] = 41.0  # the peak stays at 40
        q[41:, 0] = 41.0
    with pytest.raises(ReferenceDataError, match=rf"the {name} does not extend after seat-off"):
        detect_phase_events(q, qd)


def test_phase_start_times():
    events = PhaseEvents(seat_off=2, starts=(0, 1, 2, 3, 5))
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    times = events.times_s(t)
    assert list(times) == ["Seated", "Push-Up", "Mid-Stand", "Stand", "Final Stand", "seat_off"]
    assert [times[k] for k in list(times)[:4]] == [0.0, 0.5, 1.0, 1.5]
    assert math.isnan(times["Final Stand"]) and times["seat_off"] == 1.0
    assert label_phases(events, 5).tolist() == [0, 1, 2, 3, 3]


@pytest.mark.parametrize(
    ("cfg", "message"),
    [
        ({"onset_fraction": 0.0}, r"reference\.phases\.onset_fraction=0: must be in \(0, 1\)"),
        ({"mid_fraction": 1.0}, r"reference\.phases\.mid_fraction=1: must be in \(0, 1\)"),
        (
            {"mid_fraction": 0.95, "final_fraction": 0.95},
            r"^reference\.phases: need mid_fraction < final_fraction$",
        ),
    ],
)
def test_bad_phase_rule_names_its_key(cfg, message):
    with pytest.raises(ReferenceDataError, match=message):
        PhaseRule.from_config(cfg)


def test_phase_rule_defaults():
    assert PhaseRule.from_config({}) == PhaseRule(0.05, 0.5, 0.95)
    assert PhaseRule.from_config({"mid_fraction": 0.6}).mid_fraction == 0.6


def test_an_unnamed_input_is_called_data_in_every_refusal():
    from sts_repro.reference.processing import (
        lowpass_zero_phase,
        process_kinematics,
        resample_window,
        uniform_rate_hz,
    )

    t = np.arange(50) * 0.01
    q = np.zeros((50, 3))
    with pytest.raises(ReferenceDataError, match=r"^data: too short"):
        lowpass_zero_phase(q[:3], 100.0, 6.0, 4)
    with pytest.raises(ReferenceDataError, match=r"^data: time steps are not uniform"):
        uniform_rate_hz(np.array([0.0, 0.01, 0.03, 0.04]))
    with pytest.raises(ReferenceDataError, match=r"^data: rise window"):
        resample_window(t, q, 0.2, 9.0, 1.0, 100.0)
    uneven = t.copy()
    uneven[10:] += 0.005
    with pytest.raises(ReferenceDataError, match=r"^data: time steps are not uniform"):
        process_kinematics(uneven, q, ProcessingSettings(), (0.0, 0.3))
