"""The five sit-to-stand phases, labelled from the joint kinematics.

The paper names the phases (Seated, Push-Up, Mid-Stand, Stand, Final Stand; its Fig. 2)
but not their boundaries. Here they are cut at kinematic events of the resampled
reference, with ``h``, ``k`` hip and knee flexion and ``qd`` the joint velocities:

- seat-off ``i_so = argmax h``: the peak of trunk flexion, where the thighs leave the
  seat; a source that knows it passes it instead (the synthetic cycle's start of knee
  extension, where its hip may already sit at its limit);
- Push-Up starts at the onset of trunk flexion: the first sample before ``i_so`` with
  ``dh/dt > onset_fraction * max(dh/dt)`` (the lean forward and push from the seat);
- Mid-Stand starts at seat-off (rising from the seat to half-way up);
- Stand starts when the knee, after seat-off, has completed ``mid_fraction`` of its
  extension from ``k[i_so]`` to ``min k[i_so:]`` (half of it by default);
- Final Stand starts when the body is near upright: the first sample at which both
  the hip and the knee have completed ``final_fraction`` of their extension after
  seat-off (each from its value at ``i_so`` to its minimum after it). A joint-speed
  criterion was not used because a recording cut at its first upright posture (the
  detected OpenSim window) never comes to rest inside the window.

Each phase is the half-open interval from its start to the next start, so the labels
are non-decreasing in time; a phase can be empty (e.g. Seated for a recording that
starts while the trunk is already flexing).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from sts_repro.reference.io import ReferenceDataError
from sts_repro.reference.trajectory import PHASES


@dataclass(frozen=True)
class PhaseRule:
    """Thresholds of :func:`detect_phase_events` (fractions, see the module docstring)."""

    onset_fraction: float = 0.05
    mid_fraction: float = 0.5
    final_fraction: float = 0.95

    @classmethod
    def from_config(cls, cfg: Mapping) -> PhaseRule:
        """From the ``reference.phases`` node (:class:`sts_repro.config.PhasesConfig`)."""
        rule = cls(**cfg)
        for name, value in cfg.items():
            if not 0.0 < value < 1.0:
                raise ReferenceDataError(f"reference.phases.{name}={value:g}: must be in (0, 1)")
        if not rule.mid_fraction < rule.final_fraction:
            raise ReferenceDataError("reference.phases: need mid_fraction < final_fraction")
        return rule


@dataclass(frozen=True)
class PhaseEvents:
    """Sample indices of the events; ``starts[p]`` is where phase ``p`` begins."""

    seat_off: int
    starts: tuple[int, int, int, int, int]

    def times_s(self, t: np.ndarray) -> dict[str, float]:
        """Start time of each phase, and of seat-off, in s (``nan`` for an empty end phase)."""
        out = {name: _time_at(t, i) for name, i in zip(PHASES, self.starts, strict=True)}
        out["seat_off"] = _time_at(t, self.seat_off)
        return out


def _time_at(t: np.ndarray, i: int) -> float:
    return float(t[i]) if i < len(t) else float("nan")


def detect_phase_events(
    q: np.ndarray,
    qd: np.ndarray,
    rule: PhaseRule = PhaseRule(),
    seat_off_index: int | None = None,
) -> PhaseEvents:
    """Locate seat-off and the start of each phase in ``q``, ``qd`` ((N, 3), rad, rad/s).

    ``seat_off_index`` replaces the detected seat-off when the source knows it (the
    synthetic cycle, whose hip may stay at its peak for a while after seat-off).
    """
    hip, knee = q[:, 0], q[:, 1]
    hip_vel = qd[:, 0]  # only the hip velocity is used
    i_so = int(np.argmax(hip)) if seat_off_index is None else int(seat_off_index)
    if not 0 < i_so < len(hip) - 1:
        raise ReferenceDataError(f"seat-off at sample {i_so} is not inside the cycle")

    rising = hip_vel[: i_so + 1]
    peak_rate = float(rising.max())
    onset = int(np.argmax(rising > rule.onset_fraction * peak_rate)) if peak_rate > 0 else i_so

    knee_done = _extension_done(knee, i_so, "knee")
    hip_done = _extension_done(hip, i_so, "hip")
    stand = i_so + int(np.argmax(knee_done >= rule.mid_fraction))
    both = np.minimum(knee_done, hip_done)[stand - i_so :]
    final = stand + int(np.argmax(both >= rule.final_fraction))
    return PhaseEvents(seat_off=i_so, starts=(0, onset, i_so, stand, final))


def _extension_done(x: np.ndarray, i_so: int, name: str) -> np.ndarray:
    """Fraction of the extension from ``x[i_so]`` to ``min x[i_so:]`` done, for samples from i_so.

    The running minimum is used so the fraction never decreases (a joint that flexes
    again at the end of a recording does not leave a phase).
    """
    after = np.minimum.accumulate(x[i_so:])
    excursion = x[i_so] - after[-1]
    if excursion <= 0:
        raise ReferenceDataError(f"the {name} does not extend after seat-off")
    return (x[i_so] - after) / excursion


def label_phases(events: PhaseEvents, n: int) -> np.ndarray:
    """Integer phase index (into :data:`PHASES`) of each of ``n`` samples."""
    labels = np.zeros(n, dtype=np.int64)
    for p, start in enumerate(events.starts[1:], start=1):
        labels[start:] = p
    return labels
