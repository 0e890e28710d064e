"""A subject's plant and reference from config: the stages that run a controller build
them alike.

:func:`value_overrides` sets a subject's ``plant`` overrides
(:meth:`sts_repro.model.population.Subject.plant_overrides`) on a config for the length of
a ``with`` block; :func:`build_reference` builds the reference of ``cfg.reference`` on
``cfg.plant`` as ``make reference`` does; :func:`load_stage_reference` reads the
reference artifact the evaluation and sweep stages run.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import DictConfig, OmegaConf

from sts_repro.reference.io import ReferenceDataError, load_reference
from sts_repro.reference.opensim import OpenSimSettings, opensim_kinematics
from sts_repro.reference.phases import PhaseRule, detect_phase_events, label_phases
from sts_repro.reference.processing import ProcessingSettings, process_kinematics
from sts_repro.reference.synthetic import BalanceModel, SyntheticSettings, synthetic_cycle
from sts_repro.reference.trajectory import REFERENCE_JOINTS, Reference
from sts_repro.task import SitToStandPhysics


class EvaluationError(ValueError):
    """A configuration or input problem of the evaluation or sweep stages (one line)."""


class OverrideError(ValueError):
    """A ``key=value`` override of a key the config does not have (one line naming it)."""


SOURCES = ("synthetic", "opensim")


def build_reference(cfg: Mapping) -> tuple[Reference, dict[str, Any]]:
    """The reference of ``cfg.reference`` and what is known about how it was made.

    The synthetic source balances its cycle on the plant seated at its own start,
    ``reference.synthetic.seated_deg``.

    Returns the reference and a meta dict with ``source``, ``seat_off_index``, the
    phase start times and source details (the OpenSim file and window, or the synthetic
    cycle's balance at seat-off).
    """
    rcfg = cfg["reference"]
    source = str(rcfg["source"])
    if source not in SOURCES:
        raise ReferenceDataError(f"reference.source={source!r}: expected one of {SOURCES}")
    settings = ProcessingSettings.from_config(rcfg)
    rule = PhaseRule.from_config(rcfg["phases"])
    meta: dict[str, Any] = {
        "source": source,
        "processing": {
            "cutoff_hz": settings.cutoff_hz,
            "filter_order": settings.filter_order,
            "duration_s": settings.duration_s,
            "rate_hz": settings.rate_hz,
            "derivatives": "cubic spline through the filtered raw samples",
        },
    }
    seat_off_index = None
    if source == "synthetic":
        syn = SyntheticSettings.from_config(rcfg["synthetic"])
        seated = dict(zip(REFERENCE_JOINTS, syn.seated_deg, strict=True))
        physics = SitToStandPhysics.from_config(cfg["plant"], seated)
        cycle = synthetic_cycle(syn, BalanceModel(physics))
        kin, window = process_kinematics(cycle.t, cycle.q, settings, None, "synthetic cycle")
        seat_off_index = int(round(syn.seat_off * (len(kin.t) - 1)))
        req = cycle.requirement
        meta["synthetic"] = {
            "raw_samples": len(cycle.t),
            "seat_off_hip_needed_deg": req.hip_needed_deg,
            "seat_off_trunk_needed_deg": req.trunk_needed_deg,
            "seat_off_com_reach_m": req.reach_x_m,
            "seat_off_com_target_m": req.target_x_m,
            "com_target_behind_heel_m": cycle.com_behind_heel_m,
        }
    else:
        os_settings = OpenSimSettings.from_config(rcfg["opensim"])
        kin, window = opensim_kinematics(os_settings, settings)
        meta["opensim"] = {
            "path": str(os_settings.path),
            "side": os_settings.side,
            "signs": list(os_settings.signs),
        }
    meta["window_s"] = list(window)
    events = detect_phase_events(kin.q[:, :3], kin.qd[:, :3], rule, seat_off_index)
    ref = Reference.from_columns(kin.t, kin.q, kin.qd, kin.qdd, label_phases(events, len(kin.t)))
    meta["seat_off_index"] = events.seat_off
    meta["phase_start_s"] = events.times_s(kin.t)
    return ref, meta


def load_stage_reference(cfg: DictConfig) -> Reference:
    """The first ``cfg.evaluation.duration_s`` (all for null) of the reference artifact
    named by ``cfg.evaluation.reference_path``."""
    path = Path(cfg.evaluation.reference_path)
    if not path.exists():
        raise EvaluationError(f"{path}: reference artifact not found (run `make reference`)")
    try:
        return load_reference(path).head(cfg.evaluation.duration_s)
    except ValueError as error:
        # Reference.head names its argument duration_s; the stage's key is evaluation.duration_s.
        raise EvaluationError(f"evaluation.{error}") from None


def _parsed(overrides: Sequence[str]) -> list:
    return OverridesParser.create().parse_overrides(list(overrides)) if overrides else []


@contextmanager
def value_overrides(cfg: DictConfig, overrides: Sequence[str]) -> Iterator[DictConfig]:
    """``cfg`` with each ``key=value`` of ``overrides`` set (parsed by Hydra's grammar,
    checked by the key's schema) inside the ``with`` block and restored after it; an
    unknown key is an error naming it. (Setting and restoring a few keys is much cheaper
    than copying the typed config for every cell.)"""
    previous = []
    try:
        for override in _parsed(overrides):
            key = override.key_or_group
            old = OmegaConf.select(cfg, key, default=_MISSING)
            if old is _MISSING:
                raise OverrideError(f"{override.input_line}: no key {key} in the config")
            if OmegaConf.is_config(old):
                old = OmegaConf.to_container(old)
            previous.append((key, old))
            OmegaConf.update(cfg, key, override.value(), merge=False)
        yield cfg
    finally:
        for key, old in reversed(previous):
            OmegaConf.update(cfg, key, old, merge=False)


_MISSING = object()
