"""Every rise of a recording: seated start, standing end, and the seated-start check.

A recording of the Five Times Sit-to-Stand Test holds five rises with a sit-down
between each two. On the low-passed angles (model signs, degrees; ``h`` hip flexion,
``k`` knee flexion) a sample is *seated* when

.. math:: h \\ge h_{min}, \\quad k \\ge k_{min}, \\quad |\\dot k| \\le \\dot k_{max}

(the thighs on the seat: both joints flexed, the knee at rest; the hip may flex while
the trunk leans forward). A rise is found from each run of consecutive seated samples
(:func:`detect_rises`):

- seat-off ``i_so``: the last peak of ``h`` (prominence
  :data:`SEAT_OFF_PROMINENCE_DEG`; the largest ``h`` when there is none) from the run's
  first sample up to where the knee first comes below ``upright_knee_deg`` before the
  next seated run (no such sample: the person does not stand up, no rise). The last,
  because a sit-down lands leaning forward, and that lean is not this rise's;
- start: the onset of trunk flexion, the last sample of the seated run from its most
  upright trunk before ``i_so`` (its lowest ``h``) up to the fastest hip flexion
  before ``i_so`` whose hip flexes no faster than ``onset_speed_deg_s``; the most
  upright sample itself when the hip flexes throughout (a recording that starts while
  the trunk leans, or a sit-down followed at once by the next rise). The start is
  therefore always seated;
- end: the later of the first local minima of ``k`` and of ``h`` once each has come
  below ``upright_knee_deg`` / ``upright_hip_deg`` after ``i_so`` (the first
  near-upright posture, before the next descent; a knee that rests flexed on the seat
  after the hip's peak has no minimum that counts); a joint still extending where the
  search ends uses its last sample.

A hand-chosen window is checked with :func:`refuse_unseated_start`: a reference that
starts standing would hold a standing knee under a flexing hip while "seated".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from sts_repro.reference.io import ReferenceDataError

SEATED_ANGLES: tuple[str, ...] = ("hip", "knee", "ankle", "trunk")
"""The columns of a rise's seated posture (the first four of the source's kinematics)."""
SEAT_OFF_PROMINENCE_DEG = 5.0
"""How far a hip peak must rise above the hip on either side to be a rise's seat-off
(``scipy.signal.find_peaks``'s prominence): the low-passed angles ripple far less."""


@dataclass(frozen=True)
class RiseDetection:
    """Thresholds of :func:`detect_rises` (raw time, degrees, see the module docstring)."""

    onset_speed_deg_s: float = 10.0
    upright_knee_deg: float = 20.0
    upright_hip_deg: float = 20.0
    seated_hip_min_deg: float = 45.0
    seated_knee_min_deg: float = 60.0
    seated_knee_speed_deg_s: float = 30.0


@dataclass(frozen=True)
class Rise:
    """One rise of a recording, in the record's time.

    Attributes
    ----------
    number : 1-based position in the record.
    start_s, seat_off_s, end_s : seated start, hip peak and standing end, s.
    seated_deg : ``{hip, knee, ankle, trunk}`` at the start (low-passed), deg.
    """

    number: int
    start_s: float
    seat_off_s: float
    end_s: float
    seated_deg: dict[str, float]

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    @property
    def window_s(self) -> tuple[float, float]:
        return (self.start_s, self.end_s)


def seated_samples(t: np.ndarray, q: np.ndarray, rule: RiseDetection) -> np.ndarray:
    """``(M,)`` bool: the samples of ``q`` (rad, hip and knee first) that are seated."""
    h, k = np.rad2deg(q[:, 0]), np.rad2deg(q[:, 1])
    kd = np.gradient(k, t)
    return (
        (h >= rule.seated_hip_min_deg)
        & (k >= rule.seated_knee_min_deg)
        & (np.abs(kd) <= rule.seated_knee_speed_deg_s)
    )


def detect_rises(
    t: np.ndarray, q: np.ndarray, rule: RiseDetection = RiseDetection(), where: str = "data"
) -> list[Rise]:
    """Every complete rise of low-passed angles ``q`` ((M, >=4) rad, hip, knee, ankle,
    trunk first) sampled at ``t`` (s), in time order (module docstring).

    Raises
    ------
    ReferenceDataError
        When the record holds no complete rise; the message says what was found.
    """
    seated = seated_samples(t, q, rule)
    runs = _runs(seated)
    if not runs:
        h, k = np.rad2deg(q[0, :2])
        raise ReferenceDataError(
            f"{where}: no seated sample (seated needs hip >= {rule.seated_hip_min_deg:g} "
            f"and knee >= {rule.seated_knee_min_deg:g} deg with the knee slower than "
            f"{rule.seated_knee_speed_deg_s:g} deg/s; the record starts at hip {h:.1f}, "
            f"knee {k:.1f} deg)"
        )
    rises, why_not = [], ""
    for (first, last), next_first in zip(runs, [r[0] for r in runs[1:]] + [len(t)], strict=True):
        try:
            i_start, i_so, i_end = _rise_in(t, q, rule, first, last, next_first)
        except _NoRise as reason:
            why_not = f"{reason} after the seated run at {t[first]:g}-{t[last]:g} s"
            continue
        seated_deg = np.rad2deg(q[i_start, : len(SEATED_ANGLES)])
        rises.append(
            Rise(
                number=len(rises) + 1,
                start_s=float(t[i_start]),
                seat_off_s=float(t[i_so]),
                end_s=float(t[i_end]),
                seated_deg=dict(zip(SEATED_ANGLES, map(float, seated_deg), strict=True)),
            )
        )
    if not rises:
        raise ReferenceDataError(f"{where}: no complete rise ({why_not})")
    return rises


class _NoRise(Exception):
    """A seated run not followed by a complete rise (the message says why)."""


def _rise_in(
    t: np.ndarray, q: np.ndarray, rule: RiseDetection, first: int, last: int, stop: int
) -> tuple[int, int, int]:
    """Start, seat-off and end indices of the rise after the seated run ``[first, last]``,
    searched before ``stop`` (the next seated run)."""
    h, k = np.rad2deg(q[:stop, 0]), np.rad2deg(q[:stop, 1])
    standing = np.nonzero(k[last:] < rule.upright_knee_deg)[0]
    if standing.size == 0:
        raise _NoRise(f"the knee does not come below {rule.upright_knee_deg:g} deg")
    i_up = last + int(standing[0])
    # A sit-down lands leaning forward: this rise's lean is the last hip peak before the
    # knee is straight, and it starts from the most upright trunk before that peak.
    peaks, _ = signal.find_peaks(h[first : i_up + 1], prominence=SEAT_OFF_PROMINENCE_DEG)
    i_so = first + int(peaks[-1] if peaks.size else np.argmax(h[first : i_up + 1]))
    i_low = first + int(np.argmin(h[first : i_so + 1]))
    hd = np.gradient(h, t[:stop])
    i_fast = i_low + int(np.argmax(hd[i_low : i_so + 1]))
    slow = np.nonzero(hd[i_low : min(i_fast, last) + 1] <= rule.onset_speed_deg_s)[0]
    i_start = i_low + int(slow[-1]) if slow.size else i_low
    ends = []
    for name, x, limit in (("knee", k, rule.upright_knee_deg), ("hip", h, rule.upright_hip_deg)):
        upright = np.nonzero(x[i_so:] < limit)[0]
        if upright.size == 0:
            raise _NoRise(
                f"the {name} does not come below {limit:g} deg after seat-off at {t[i_so]:g} s"
            )
        ends.append(_first_local_min(x, i_so + int(upright[0])))
    return i_start, i_so, max(ends)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` index of each run of consecutive True samples."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    firsts, lasts = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1
    return list(zip(firsts.tolist(), lasts.tolist(), strict=True))


def _first_local_min(x: np.ndarray, after: int) -> int:
    """Index of the first local minimum of ``x`` after ``after`` (the last sample if none)."""
    d = np.diff(x[after:])
    rising = np.nonzero(d >= 0)[0]
    # The first non-negative step after at least one falling step.
    falling_seen = np.nonzero(d < 0)[0]
    if falling_seen.size == 0:
        return after
    rising = rising[rising > falling_seen[0]]
    return after + int(rising[0]) if rising.size else len(x) - 1


def refuse_unseated_start(
    t: np.ndarray, q: np.ndarray, start_s: float, rule: RiseDetection, where: str = "data"
) -> None:
    """Refuse a window that does not start seated (rule of the module docstring), naming
    the start time and its angles; ``q`` (M, >=4) rad low-passed, sampled at ``t`` (s)."""
    i = int(np.argmin(np.abs(t - start_s)))
    if seated_samples(t, q, rule)[i]:
        return
    deg = np.rad2deg(q[i, : len(SEATED_ANGLES)])
    # Rounded first, so that a knee at rest prints 0, not -0.
    knee_speed = float(np.round(np.gradient(np.rad2deg(q[:, 1]), t)[i])) + 0.0
    angles = ", ".join(f"{j} {v:.1f}" for j, v in zip(SEATED_ANGLES, deg, strict=True))
    raise ReferenceDataError(
        f"{where}: the window starts at {t[i]:g} s, not seated ({angles} deg, knee speed "
        f"{knee_speed:.0f} deg/s; seated needs hip >= {rule.seated_hip_min_deg:g} and knee >= "
        f"{rule.seated_knee_min_deg:g} deg, knee slower than "
        f"{rule.seated_knee_speed_deg_s:g} deg/s): start it seated or choose "
        "reference.opensim.rise"
    )
