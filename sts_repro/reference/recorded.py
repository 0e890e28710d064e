"""A recording's references: every rise built, checked on the plant and listed.

For an OpenSim recording the reference stage first builds every rise the file holds
(:func:`~sts_repro.reference.rises.detect_rises`), and a hand-chosen window when one is
set, each as its own reference: the paper's processing, the seated hold, the phases.
Each is then checked on the plant seated at its own first sample
(:mod:`~sts_repro.reference.plant_check`): its balance by the inverse-dynamics centre of
pressure, and whether the plant's seat lets the hips go where the reference's seat-off
says. A reference the seat contradicts, or one whose phases cannot be found, carries
the reason in ``problem``: it is never evaluated as it is (:func:`chosen_references`
refuses it when asked for alone and skips it under ``rise=all``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sts_repro.reference.io import ReferenceDataError
from sts_repro.reference.opensim import (
    OpenSimSettings,
    Recording,
    chosen_windows,
    read_recording,
    window_kinematics,
)
from sts_repro.reference.phases import PhaseRule, detect_phase_events, label_phases
from sts_repro.reference.plant_check import (
    Balance,
    StaticCheck,
    seat_contradiction,
    static_check,
)
from sts_repro.reference.processing import ProcessedKinematics, ProcessingSettings
from sts_repro.reference.rises import SEATED_ANGLES
from sts_repro.reference.trajectory import Reference
from sts_repro.task import SitToStandPhysics

RISE_LIST_COLUMNS: tuple[str, ...] = (
    "rise",
    "start_s",
    "end_s",
    "duration_s",
    *(f"seated_{joint}_deg" for joint in SEATED_ANGLES),
    "balanceable",
    "cop_outside_s",
    "cop_outside_max_m",
    "com_behind_heel_m",
    "hips_leave_seat_s",
    "seat_off_s",
    "status",
)
"""The columns of ``rises.csv``: one row per rise (times in the file's seconds, except
``seat_off_s`` and ``hips_leave_seat_s``, in the reference's normalized time)."""


def processing_meta(settings: ProcessingSettings) -> dict[str, Any]:
    """The processing of a reference, for its ``meta``."""
    return {
        "cutoff_hz": settings.cutoff_hz,
        "filter_order": settings.filter_order,
        "duration_s": settings.duration_s,
        "rate_hz": settings.rate_hz,
        "derivatives": "cubic spline through the filtered raw samples",
    }


def labelled_reference(
    kin: ProcessedKinematics, rule: PhaseRule, seat_off_index: int | None = None
) -> tuple[Reference, dict[str, Any]]:
    """The reference of resampled kinematics with its phases, and the phases' meta."""
    events = detect_phase_events(kin.q[:, :3], kin.qd[:, :3], rule, seat_off_index)
    ref = Reference.from_columns(kin.t, kin.q, kin.qd, kin.qdd, label_phases(events, len(kin.t)))
    return ref, {"seat_off_index": events.seat_off, "phase_start_s": events.times_s(kin.t)}


@dataclass
class RiseReference:
    """One rise (``number``; None for a hand-chosen window) built and checked.

    ``reference``, ``meta`` and ``check`` are None when it could not be built;
    ``problem`` says why it cannot be used (None: it can); ``chosen`` whether the
    settings ask for it.
    """

    number: int | None
    window_s: tuple[float, float]
    seated_deg: dict[str, float]
    chosen: bool
    reference: Reference | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    check: StaticCheck | None = None
    problem: str | None = None

    @property
    def label(self) -> str:
        start, end = self.window_s
        name = "the window" if self.number is None else f"rise {self.number}"
        return f"{name} ({start:g}-{end:g} s)"

    def row(self) -> dict[str, Any]:
        """Its row of :data:`RISE_LIST_COLUMNS`."""
        start, end = self.window_s
        balance = None if self.check is None else Balance.of(self.check)
        row = {
            "rise": "window" if self.number is None else self.number,
            "start_s": start,
            "end_s": end,
            "duration_s": end - start,
            **{f"seated_{j}_deg": self.seated_deg[j] for j in SEATED_ANGLES},
            "balanceable": None if balance is None else balance.balanceable,
            "cop_outside_s": np.nan if balance is None else balance.cop_outside_s,
            "cop_outside_max_m": np.nan if balance is None else balance.cop_outside_max_m,
            "com_behind_heel_m": np.nan if balance is None else balance.com_behind_heel_m,
            "hips_leave_seat_s": np.nan,
            "seat_off_s": np.nan,
        }
        if self.check is not None:
            lifted = self.check.hips_leave_seat_s
            row["hips_leave_seat_s"] = np.nan if lifted is None else lifted
            row["seat_off_s"] = self.meta["phase_start_s"]["seat_off"]
        status = "chosen" if self.chosen else "listed"
        row["status"] = status if self.problem is None else f"cannot be used: {self.problem}"
        return row


def recording_references(cfg: Mapping) -> tuple[OpenSimSettings, list[RiseReference]]:
    """Every rise of the recording of ``cfg.reference.opensim`` (and its hand-chosen
    window), each built and checked on the plant (module docstring)."""
    rcfg = cfg["reference"]
    settings = OpenSimSettings.from_config(rcfg["opensim"])
    processing = ProcessingSettings.from_config(rcfg)
    rule = PhaseRule.from_config(rcfg["phases"])
    max_lag_s = float(rcfg["opensim"]["seat_lag_max_fraction"]) * processing.duration_s
    recording = read_recording(settings, processing)
    chosen = chosen_windows(settings, recording)
    chosen_numbers = {number for number, _ in chosen}
    out = [
        RiseReference(r.number, r.window_s, r.seated_deg, r.number in chosen_numbers)
        for r in recording.rises
    ]
    if chosen[0][0] is None:  # a hand-chosen window
        out.append(RiseReference(None, chosen[0][1], _seated_at(recording, chosen[0][1]), True))
    for item in out:
        _build(cfg, item, settings, processing, rule, recording, max_lag_s)
    return settings, out


def _seated_at(recording: Recording, window_s: tuple[float, float]) -> dict[str, float]:
    i = int(np.argmin(np.abs(recording.t - window_s[0])))
    deg = np.rad2deg(recording.q_filtered[i, : len(SEATED_ANGLES)])
    return dict(zip(SEATED_ANGLES, map(float, deg), strict=True))


def _build(
    cfg: Mapping,
    item: RiseReference,
    settings: OpenSimSettings,
    processing: ProcessingSettings,
    rule: PhaseRule,
    recording: Recording,
    max_lag_s: float,
) -> None:
    """Build ``item``'s reference and check it on its plant, in place."""
    try:
        kin = window_kinematics(settings, processing, recording, item.window_s)
        ref, phases = labelled_reference(kin, rule)
    except ReferenceDataError as error:
        item.problem = str(error)
        return
    item.reference = ref
    item.meta = {
        "source": "opensim",
        "processing": processing_meta(processing),
        "opensim": {
            "path": str(settings.path),
            "side": settings.side,
            "signs": list(settings.signs),
            "rise": item.number,
        },
        "window_s": list(item.window_s),
        **phases,
    }
    physics = SitToStandPhysics.from_config(cfg["plant"], ref.seated_posture_deg())
    item.check = static_check(physics, ref, phases["seat_off_index"])
    item.meta["static_check"] = item.check.as_dict()
    item.problem = seat_contradiction(item.check, phases["phase_start_s"]["seat_off"], max_lag_s)


def chosen_references(settings: OpenSimSettings, rises: list[RiseReference]) -> list[RiseReference]:
    """The references to write: the one asked for (refused with its reason when it
    cannot be used), or under ``rise=all`` every rise that can (none: refused)."""
    chosen = [r for r in rises if r.chosen]
    if not settings.every_rise:
        if chosen[0].problem is not None:
            raise ReferenceDataError(f"{settings.path}: {chosen[0].label}: {chosen[0].problem}")
        return chosen
    usable = [r for r in chosen if r.problem is None]
    if not usable:
        raise ReferenceDataError(
            f"{settings.path}: no rise can be used ({chosen[0].label}: {chosen[0].problem})"
        )
    return usable


def rise_list_lines(rows: list[Mapping[str, Any]]) -> list[str]:
    """The rise list as the stage logs it: one line per rise."""
    lines = [f"rises found: {sum(isinstance(r['rise'], int) for r in rows)}"]
    for row in rows:
        seated = ", ".join(f"{j} {row[f'seated_{j}_deg']:.1f}" for j in SEATED_ANGLES)
        if row["balanceable"] is None:
            balance = "not built"
        elif row["balanceable"]:
            balance = "balanceable (COP inside the soles)"
        else:
            balance = (
                f"not balanceable (COP outside the soles {row['cop_outside_s']:.2f} s, at most "
                f"{100 * row['cop_outside_max_m']:.1f} cm; COM behind the heel by "
                f"{100 * row['com_behind_heel_m']:.1f} cm)"
            )
        lines.append(
            f"  {row['rise']}: {row['start_s']:.2f}-{row['end_s']:.2f} s "
            f"({row['duration_s']:.2f} s), seated {seated} deg; {balance}; {row['status']}"
        )
    return lines


RISES_DIR = "rises"
"""Under ``paths.reference_dir``, with ``reference.opensim.rise=all``: one folder
``rise_<k>`` per usable rise (the artifacts of one reference each) and the manifest
``rises.json`` (``file``, ``references``: rise -> its ``reference.npz`` relative to the
manifest, ``skipped``: rise -> why)."""


def rises_manifest_path(reference_dir: Path) -> Path:
    """Where ``rise=all`` writes its manifest (:data:`RISES_DIR`)."""
    return Path(reference_dir) / RISES_DIR / "rises.json"


def read_rises_manifest(path: Path) -> tuple[str, dict[int, Path]]:
    """The recording's file and ``{rise: reference.npz path}`` of a rises manifest."""
    try:
        manifest = json.loads(Path(path).read_text())
        return str(manifest["file"]), {
            int(k): Path(path).parent / rel for k, rel in manifest["references"].items()
        }
    except (OSError, ValueError, KeyError) as error:
        raise ReferenceDataError(f"{path}: not a rises manifest ({error})") from None
