"""A recording's file: written whole or not at all, and read back as entity -> components.

Recordings are written to a temporary file beside the target and renamed when complete
(:func:`recording`), each with a default blueprint that opens on a useful layout
(:mod:`sts_repro.logging.blueprints`).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from sts_repro.artifacts import atomic_path

APPLICATION_ID = "sts_repro"


class RecordingInputError(ValueError):
    """An array given to a recording helper has the wrong shape or content."""


@contextmanager
def recording(
    path: str | os.PathLike[str],
    *,
    blueprint: rrb.BlueprintLike | None = None,
    application_id: str = APPLICATION_ID,
    recording_id: str | None = None,
) -> Iterator[rr.RecordingStream]:
    """A recording stream saved to ``path`` when the ``with`` block ends without error.

    Data go to a temporary file in the same directory, renamed over ``path`` once the
    stream is flushed; on an exception the temporary file is removed and ``path`` is
    left as it was.
    """
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    with atomic_path(path) as tmp:
        try:
            rec.save(tmp, default_blueprint=blueprint)
            yield rec
            rec.flush()
        finally:
            rec.disconnect()


def entity_components(path: str | os.PathLike[str]) -> dict[str, dict[str, int]]:
    """What a recording holds: entity path -> component column -> number of rows.

    Reads the file with ``rerun.chunk.RrdReader``; components are named as rerun names
    them (``Scalars:scalars``, ``Transform3D:translation``,
    ``VideoFrameReference:timestamp``, ``AssetVideo:blob``, ...).
    """
    out: dict[str, dict[str, int]] = {}
    for chunk in RrdReader(Path(path)).stream().to_chunks():
        components = out.setdefault(chunk.entity_path, {})
        timelines = set(chunk.timeline_names)
        for column in chunk.to_record_batch().schema.names:
            if column.startswith("rerun.controls") or column in timelines:
                continue
            components[column] = components.get(column, 0) + chunk.num_rows
    return out
