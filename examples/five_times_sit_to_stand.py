"""Write a five-times-sit-to-stand ``.mot`` made of a real recorded rise.

    python examples/five_times_sit_to_stand.py ../shared/data/opensim/STS1_first_rise.mot \
        /tmp/five_times_sts.mot

The source is the shared OpenSim recording: an excerpt (0-1.30 s) of
``testData/mocap/STS1.mot`` of the public repository ``Seeeeeyo/opencap-visualizer``
(commit ec11216de723ace950673a1b141d0e4d8b6acf9c), OpenCap validation data of one person
doing repeated sit-stand-sit cycles, 100 Hz, all 36 coordinates (both legs, pelvis,
lumbar, arms). Its rise, seated at 0 s to upright at 0.96 s, is used five times, each
time compressed to one of :data:`RISE_DURATIONS_S` (the public Five Times Sit-to-Stand
recording's rises last 0.4-0.8 s); between two rises the person stands still, then sits
down along the same rise played backwards (a stand-to-sit passes the same postures), and
sits still. Every column is the recording's, time-warped; the file is written where the
second argument says (never into the repository: it is data).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from sts_repro.reference.mot import read_mot

RISE_END_S = 0.96  # the shared recording's first upright posture (its detected rise end)
RISE_DURATIONS_S = (0.8, 0.55, 0.7, 0.45, 0.65)
STANDING_S, SIT_DOWN_S, SEATED_S = 0.4, 1.0, 0.3
RATE_HZ = 100.0


def warped(t: np.ndarray, data: np.ndarray, duration_s: float, backwards: bool) -> np.ndarray:
    """The rows of ``data`` over ``[0, RISE_END_S]`` replayed in ``duration_s`` at
    ``RATE_HZ`` (linear interpolation per column), backwards if asked."""
    n = int(round(duration_s * RATE_HZ))
    source_t = np.linspace(0.0, RISE_END_S, n, endpoint=False)
    if backwards:
        source_t = RISE_END_S - source_t
    return np.column_stack([np.interp(source_t, t, column) for column in data.T])


def five_rises(source: Path) -> tuple[list[str], np.ndarray]:
    """The header lines (to ``endheader``), the column line, and the rows (time first)."""
    mot = read_mot(source)
    t, values = mot.data[:, 0], mot.data[:, 1:]
    seated = warped(t, values, 1.0 / RATE_HZ, backwards=False)[:1]
    standing = np.column_stack([np.interp(RISE_END_S, t, column) for column in values.T])
    blocks = []
    for k, duration in enumerate(RISE_DURATIONS_S):
        blocks.append(np.repeat(seated, int(SEATED_S * RATE_HZ), 0))
        blocks.append(warped(t, values, duration, backwards=False))
        blocks.append(np.repeat(standing, int(STANDING_S * RATE_HZ), 0))
        if k < len(RISE_DURATIONS_S) - 1:
            blocks.append(warped(t, values, SIT_DOWN_S, backwards=True))
    rows = np.vstack(blocks)
    rows = np.column_stack([np.arange(len(rows)) / RATE_HZ, rows])
    header = source.read_text().splitlines()
    end = next(i for i, line in enumerate(header) if line.strip().lower() == "endheader")
    lines = [
        f"nRows={len(rows)}" if line.lower().startswith("nrows=") else line
        for line in header[: end + 1]
    ]
    return lines + ["\t".join(mot.columns)], rows


def main(source: str, target: str) -> None:
    lines, rows = five_rises(Path(source))
    body = ["\t".join(f"{v:.8f}" for v in row) for row in rows]
    Path(target).write_text("\n".join(lines + body) + "\n")
    print(f"wrote {target}: {len(rows)} rows, {rows[-1, 0]:.2f} s, rises {RISE_DURATIONS_S} s")


if __name__ == "__main__":
    main(*sys.argv[1:3])
