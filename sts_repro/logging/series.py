"""What every recording's time series share: a colour per controller and leg, a shape
check with a one-line error, one series sent as whole columns, the phase changes as text.

Every 1 kHz series is sent as whole columns with ``send_columns`` after the run (one
``rr.log`` per step is far slower).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import rerun as rr

from sts_repro.logging.recording import RecordingInputError
from sts_repro.logging.scene import SIM_TIME
from sts_repro.reference.trajectory import PHASES

GAINS: tuple[str, str, str] = ("k1", "k2", "Kr")

# Colour per controller (tab10); the left leg is drawn lighter than the right.
_PALETTE = np.array(
    [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [188, 189, 34],
        [23, 190, 207],
        [127, 127, 127],
    ],
    dtype=np.uint8,
)
REFERENCE_RGB = (230, 230, 230)
GAIN_RGB = ((230, 80, 80), (80, 200, 120), (90, 140, 240))


def series_color(index: int, side: str = "right") -> list[int]:
    """The palette's ``index``-th colour (wrapping), lighter for the left leg."""
    rgb = _PALETTE[index % len(_PALETTE)].astype(float)
    if side == "left":
        rgb = rgb + 0.45 * (255.0 - rgb)
    return [int(round(c)) for c in rgb]


def log_series(
    rec: rr.RecordingStream,
    entity: str,
    time: rr.TimeColumn | Sequence[rr.TimeColumn],
    values: np.ndarray,
    *,
    name: str,
    color: Sequence[int],
    width: float = 1.5,
) -> None:
    """One scalar series at ``entity``: its line style (static), then every value at once."""
    rec.log(entity, rr.SeriesLines(names=name, colors=[color], widths=width), static=True)
    indexes = [time] if isinstance(time, rr.TimeColumn) else list(time)
    rec.send_columns(entity, indexes=indexes, columns=rr.Scalars.columns(scalars=values))


def require_shape(name: str, array: Any, shape: tuple[int | None, ...], owner: str) -> np.ndarray:
    """``array`` as an ndarray of ``shape`` (None: any length there).

    Raises
    ------
    RecordingInputError
        ``<owner>: <name> has shape (...), expected (...)``.
    """
    array = np.asarray(array)
    ok = array.ndim == len(shape) and all(
        s is None or s == a for s, a in zip(shape, array.shape, strict=False)
    )
    if not ok:
        want = ", ".join("K" if s is None else str(s) for s in shape)
        raise RecordingInputError(f"{owner}: {name} has shape {array.shape}, expected ({want})")
    return array


def log_phase_events(
    rec: rr.RecordingStream, entity: str, t: np.ndarray, phase: np.ndarray
) -> None:
    """A text row ``phase: <name>`` at each sample of ``t`` where ``phase`` changes."""
    starts = np.flatnonzero(np.r_[True, phase[1:] != phase[:-1]])
    names = [PHASES[p] if 0 <= p < len(PHASES) else f"phase {p}" for p in phase[starts]]
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn(SIM_TIME, duration=t[starts])],
        columns=rr.TextLog.columns(
            text=[f"phase: {n}" for n in names], level=["INFO"] * len(names)
        ),
    )
