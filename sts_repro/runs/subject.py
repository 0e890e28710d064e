"""A subject's plant and reference from config: the stages that run a controller build
them alike.

:func:`value_overrides` sets a subject's ``plant`` overrides
(:meth:`sts_repro.model.population.Subject.plant_overrides`) on a config for the length of
a ``with`` block; :func:`build_reference` builds the reference of ``cfg.reference`` on
``cfg.plant`` as ``make reference`` does; :func:`load_stage_reference` reads the
reference artifact the evaluation and sweep stages run; :class:`Plants` keeps compiled
plants for the next run on the same one.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import DictConfig, OmegaConf

from sts_repro.reference.io import ReferenceDataError, load_reference
from sts_repro.reference.phases import PhaseRule
from sts_repro.reference.processing import ProcessingSettings, process_kinematics
from sts_repro.reference.recorded import (
    chosen_references,
    labelled_reference,
    processing_meta,
    read_rises_manifest,
    recording_references,
    rises_manifest_path,
)
from sts_repro.reference.synthetic import BalanceModel, SyntheticSettings, synthetic_cycle
from sts_repro.reference.trajectory import REFERENCE_JOINTS, Reference
from sts_repro.task import SitToStandPhysics
from sts_repro.task.actuation import Actuation
from sts_repro.task.human import HumanAssist


class EvaluationError(ValueError):
    """A configuration or input problem of the evaluation or sweep stages (one line)."""


class OverrideError(ValueError):
    """A ``key=value`` override of a key the config does not have (one line naming it)."""


SOURCES = ("synthetic", "opensim")

MJCF_NODES = ("plant", "controller_model", "friction", "sensing")
"""The config nodes a compiled plant is built from
(:meth:`~sts_repro.task.SitToStandPhysics.from_config`; ``sensing`` decides whether the
controllers' nominal model is the plant itself). The ``actuation`` and ``human`` models
are the closed loop's, read when a rollout starts."""


class Plants:
    """Compiled plants, kept for the next run on the same one: a plant is compiled again
    only when what it is built from (:data:`MJCF_NODES` and the seated posture) is not
    among the last ``kept``; its actuation and human models are set from the config at
    every :meth:`get`.

    A rollout starts from the plant's seated keyframe (state, time and warm-start reset)
    and its closed loop is made anew, so runs on one plant (a study's disturbance levels,
    or its actuation levels for each of its subjects) can share its compiled model;
    building and compiling the MJCF costs about as much as a 10 s rollout.
    """

    def __init__(self, kept: int = 4) -> None:
        self.kept = kept
        self._plants: OrderedDict[str, SitToStandPhysics] = OrderedDict()

    def get(self, cfg: Mapping, seated_deg: Mapping[str, float]) -> SitToStandPhysics:
        """The plant of ``cfg`` seated at ``seated_deg``."""
        nodes = [cfg.get(node) for node in MJCF_NODES]
        plain = [
            OmegaConf.to_container(n, resolve=True) if OmegaConf.is_config(n) else n for n in nodes
        ]
        key = json.dumps([plain, dict(seated_deg)], sort_keys=True, default=str)
        if key in self._plants:
            self._plants.move_to_end(key)
        else:
            self._plants[key] = SitToStandPhysics.from_config(cfg["plant"], seated_deg, cfg)
            while len(self._plants) > self.kept:
                self._plants.popitem(last=False)
        physics = self._plants[key]
        physics.actuation = Actuation.from_config(cfg.get("actuation"))
        physics.human = HumanAssist.from_config(cfg.get("human"))
        return physics


def build_reference(cfg: Mapping) -> tuple[Reference, dict[str, Any]]:
    """The one reference of ``cfg.reference`` and what is known about how it was made.

    The synthetic source balances its cycle on the plant seated at its own start,
    ``reference.synthetic.seated_deg``; an OpenSim recording gives its chosen rise
    (``reference.opensim.rise`` ``auto`` or ``k``, or the hand-chosen ``window``), built
    and checked with every other rise of the file (:mod:`sts_repro.reference.recorded`).

    Returns the reference and a meta dict with ``source``, ``seat_off_index``, the
    phase start times and source details (the OpenSim file and window, or the synthetic
    cycle's balance at seat-off).
    """
    rcfg = cfg["reference"]
    source = str(rcfg["source"])
    if source not in SOURCES:
        raise ReferenceDataError(f"reference.source={source!r}: expected one of {SOURCES}")
    if source == "opensim":
        settings, rises = recording_references(cfg)
        chosen = chosen_references(settings, rises)
        if len(chosen) != 1:
            raise ReferenceDataError("reference.opensim.rise=all builds one reference per rise")
        return chosen[0].reference, chosen[0].meta
    settings = ProcessingSettings.from_config(rcfg)
    syn = SyntheticSettings.from_config(rcfg["synthetic"])
    seated = dict(zip(REFERENCE_JOINTS, syn.seated_deg, strict=True))
    physics = SitToStandPhysics.from_config(cfg["plant"], seated)
    cycle = synthetic_cycle(syn, BalanceModel(physics))
    kin, window = process_kinematics(cycle.t, cycle.q, settings, None, "synthetic cycle")
    seat_off_index = int(round(syn.seat_off * (len(kin.t) - 1)))
    ref, phases = labelled_reference(kin, PhaseRule.from_config(rcfg["phases"]), seat_off_index)
    req = cycle.requirement
    meta = {
        "source": source,
        "processing": processing_meta(settings),
        "synthetic": {
            "raw_samples": len(cycle.t),
            "seat_off_hip_needed_deg": req.hip_needed_deg,
            "seat_off_trunk_needed_deg": req.trunk_needed_deg,
            "seat_off_com_reach_m": req.reach_x_m,
            "seat_off_com_target_m": req.target_x_m,
            "com_target_behind_heel_m": cycle.com_behind_heel_m,
        },
        "window_s": list(window),
        **phases,
    }
    return ref, meta


def load_stage_reference(cfg: DictConfig) -> Reference:
    """The first ``cfg.evaluation.duration_s`` (all for null) of the reference artifact
    named by ``cfg.evaluation.reference_path``."""
    path = Path(cfg.evaluation.reference_path)
    if not path.exists():
        raise EvaluationError(f"{path}: reference artifact not found (run `make reference`)")
    return _head(load_reference(path), cfg)


def stage_references(cfg: DictConfig) -> tuple[str | None, list[tuple[int | None, Reference]]]:
    """The references the evaluation runs: the artifact ``cfg.evaluation.reference_path``
    (rise None), or, when it does not exist and ``make reference`` wrote a recording's
    every rise (``reference.opensim.rise=all``) beside it, each rise's; each cut to
    ``cfg.evaluation.duration_s``. Returns the recording's file (None for one reference)
    and ``[(rise, reference)]``."""
    path = Path(cfg.evaluation.reference_path)
    manifest = rises_manifest_path(path.parent)
    if path.exists() or not manifest.exists():
        return None, [(None, load_stage_reference(cfg))]
    source, paths = read_rises_manifest(manifest)
    return source, [(rise, _head(load_reference(p), cfg)) for rise, p in paths.items()]


def _head(reference: Reference, cfg: DictConfig) -> Reference:
    try:
        return reference.head(cfg.evaluation.duration_s)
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
