"""TD3 training in a recording, on sequence timelines ``agent_step`` and ``episode``:
``/train/step/<name>/<joint>[/<gain>]`` and ``/train/episode/<name>/<joint>``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import rerun as rr

from sts_repro.joints import JOINTS
from sts_repro.logging.recording import RecordingInputError
from sts_repro.logging.series import GAIN_RGB, GAINS, log_series, series_color

EPISODE = "episode"
AGENT_STEP = "agent_step"


def _log_training(
    rec: rr.RecordingStream,
    root: str,
    indexes: Sequence[tuple[str, np.ndarray]],
    series: Mapping[str, Any],
) -> list[str]:
    n = indexes[0][1].size
    written: list[str] = []
    for key, values in series.items():
        values = np.asarray(values, dtype=float)
        if values.shape[:1] != (n,) or values.shape[1:] not in ((), (3,), (3, 3)):
            raise RecordingInputError(
                f"training series {key!r} has shape {values.shape}, expected ({n},), "
                f"({n}, 3) [joint] or ({n}, 3, 3) [joint, gain]"
            )
        columns: list[tuple[str, np.ndarray, str, Sequence[int]]] = []
        if values.ndim == 1:
            columns.append((f"{root}/{key}", values, key, series_color(0)))
        else:
            for j, joint in enumerate(JOINTS):
                if values.ndim == 2:
                    columns.append((f"{root}/{key}/{joint}", values[:, j], joint, series_color(j)))
                else:
                    for g, gain in enumerate(GAINS):
                        columns.append(
                            (
                                f"{root}/{key}/{joint}/{gain}",
                                values[:, j, g],
                                f"{joint} {gain}",
                                GAIN_RGB[g],
                            )
                        )
        for entity, column, label, color in columns:
            # Rows without a value (e.g. steps without an actor update) are left out,
            # so the line joins the updates that happened.
            keep = np.isfinite(column)
            if not keep.any():
                continue
            time = [rr.TimeColumn(tl, sequence=ix[keep]) for tl, ix in indexes]
            log_series(rec, entity, time, column[keep], name=label, color=color)
            written.append(entity)
    return written


def _sequence(name: str, values: Any) -> np.ndarray:
    values = np.asarray(values)
    if values.ndim != 1 or not np.issubdtype(values.dtype, np.integer):
        raise RecordingInputError(
            f"{name} must be a 1-D integer array, got {values.dtype} {values.shape}"
        )
    return values.astype(np.int64)


def log_training_steps(
    rec: rr.RecordingStream,
    agent_step: Any,
    series: Mapping[str, Any],
    *,
    prefix: str = "train",
) -> list[str]:
    """Log per-agent-step training series on the ``agent_step`` timeline.

    ``series`` maps a name to an (S,), (S, 3) [joint] or (S, 3, 3) [joint, gain] array
    aligned with ``agent_step`` (S,); NaN marks a step without a value. Suggested names:
    ``reward`` (per joint), ``critic_loss``, ``actor_loss`` (per agent),
    ``noise_std`` (per joint), ``gain_scale`` (per joint and gain). Entities are
    ``/<prefix>/step/<name>/<joint>[/<gain>]``; returns the paths written.
    """
    steps = _sequence("agent_step", agent_step)
    return _log_training(rec, f"/{prefix}/step", [(AGENT_STEP, steps)], series)


def log_training_episodes(
    rec: rr.RecordingStream,
    episode: Any,
    series: Mapping[str, Any],
    *,
    agent_step: Any | None = None,
    prefix: str = "train",
) -> list[str]:
    """Log per-episode training series on the ``episode`` timeline.

    As :func:`log_training_steps`, with one row per episode (e.g. ``return`` per joint,
    ``rmse_deg`` per joint, mean losses). If ``agent_step`` (the step at which each
    episode ended) is given, the rows are also placed on ``agent_step`` so per-episode
    and per-step plots share an axis. Entities are ``/<prefix>/episode/<name>/...``.
    """
    indexes = [(EPISODE, _sequence("episode", episode))]
    if agent_step is not None:
        steps = _sequence("agent_step", agent_step)
        if steps.size != indexes[0][1].size:
            raise RecordingInputError(
                f"agent_step has {steps.size} rows, episode has {indexes[0][1].size}"
            )
        indexes.append((AGENT_STEP, steps))
    return _log_training(rec, f"/{prefix}/episode", indexes, series)
