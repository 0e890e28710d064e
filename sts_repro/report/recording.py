"""The report's finding on the paper's 10 s normalisation, from a recorded rise.

The paper stretches every rise to 10 s (its Sec. 2.2). A real rise lasts about a second
and is carried by momentum: the body's centre of mass moves over the feet while it is
still accelerating. Stretched tenfold, the same postures are passed almost at rest, so
the feet's centre of pressure (by inverse dynamics of the stretched motion) all but
follows the static centre of mass: a rise whose COM is behind the heels after seat-off
cannot be balanced on the feet at 10 s by any controller, however well it tracks. The
section states this for each rise of the configured recording (the ``recording`` node:
the shared OpenSim recording), with the numbers of its plant check
(:mod:`sts_repro.reference.recorded`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sts_repro.reference.io import ReferenceDataError
from sts_repro.reference.recorded import recording_references

TITLE = "## A recorded rise at the paper's 10 s normalisation"


def normalisation_section(recording_cfg: Mapping, plant_cfg: Mapping) -> str:
    """The section: every rise of ``recording_cfg.opensim.path`` built at
    ``recording_cfg.duration_s`` on the plant of ``plant_cfg``, and its balance."""
    path = Path(str(recording_cfg["opensim"]["path"]))
    if not path.is_file():
        return f"{TITLE}\n\nNot evaluated: the recording `{path}` was not found.\n"
    try:
        _, rises = recording_references({"reference": recording_cfg, "plant": plant_cfg})
    except ReferenceDataError as error:
        return f"{TITLE}\n\nNot evaluated: {error}.\n"
    duration_s = float(recording_cfg["duration_s"])
    lines = [
        f"{TITLE}\n",
        f"The recording `{path}` holds {len(rises)} rise(s); each is stretched to "
        f"{duration_s:g} s as in the paper and checked on the plant seated at its start "
        "(the reference stage's check; `docs/recordings.md`).\n",
    ]
    for rise in rises:
        lines.append(f"- {_rise_sentence(rise.label, rise.row(), rise.meta, duration_s)}")
    lines.append(
        "\n**Finding.** At the paper's normalisation a recorded rise is passed almost at "
        "rest, so the feet's centre of pressure follows the static centre of mass. A rise "
        "whose centre of mass is behind the heels after seat-off, carried by its momentum "
        "in the recording, is then not balanceable on the feet: no controller can track it "
        "with the feet on the floor as the only support. This is a property of the "
        "paper's method (normalising the duration), not of the pipeline or of a "
        "controller; `cop_outside_s` of `metrics.csv` states it per run.\n"
    )
    return "\n".join(lines)


def _rise_sentence(label: str, row: Mapping[str, Any], meta: Mapping, duration_s: float) -> str:
    if row["balanceable"] is None:
        return f"{label}: not built ({row['status']})."
    stretch = duration_s / row["duration_s"]
    feet_s = duration_s - float(meta["static_check"]["feet_only_from_s"])
    text = (
        f"{label}: {row['duration_s']:.2f} s in the recording, stretched {stretch:.1f} "
        f"times. From where the seat carries nothing ({feet_s:.2f} s of the {duration_s:g} s), "
    )
    if row["balanceable"]:
        return text + "the centre of pressure stays inside the soles: balanceable."
    return text + (
        f"the centre of pressure is outside the soles for {row['cop_outside_s']:.2f} s, by "
        f"at most {100 * row['cop_outside_max_m']:.1f} cm, and the static centre of mass "
        f"comes {100 * row['com_behind_heel_m']:.1f} cm behind the heels: not balanceable."
    )
