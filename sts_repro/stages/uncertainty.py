"""The uncertainty study: the controllers over a subject population and the closed loop's
uncertainty axes (friction, sensing, actuation, a human who helps, disturbances to failure).

The study is ``uncertainty.axes`` (``conf/uncertainty/default.yaml``): every axis a list
of levels, every level a name and a list of Hydra overrides. A *cell* is one rollout:
axis x level x controller x subject (x TD3 seed); its config is the study's primary
config composed with the controller's and the level's overrides, then the subject's
(:meth:`sts_repro.model.population.Subject.plant_overrides`). Every subject gets its own
reference, built on its own plant as ``make reference`` would
(:func:`sts_repro.runs.subject.build_reference`; the synthetic cycle is balanced on
the plant, about 0.1 s per subject).

A Hydra multirun job (:func:`run`) is one axis and one controller; it runs its cells in
one process, each writing ``<out_dir>/cells/<axis>/<level>/<controller>/<subject>[_seed<k>]``
``.npz`` (the rollout at ``uncertainty.series_rate_hz``) and then ``.csv`` (its metrics
per joint, with the cell's key), both atomically. A cell whose CSV holds the key of its
config (the composed config, the package's source, the policy file) is skipped: a rerun
with nothing changed runs nothing, a killed sweep resumes where it stopped.
:func:`aggregate` gathers the cells into ``results.csv`` with a run's failure (it
diverged, or a joint's RMSE exceeded ``uncertainty.failure.rmse_bound_deg``), Table 11,
the figures and the rerun recording.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import json
import logging
import re
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import rerun as rr
import rerun.blueprint as rrb
from hydra import compose
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from sts_repro.artifacts import write_csv, write_json
from sts_repro.evaluation.metrics import torque_step_nm, tracking_metrics
from sts_repro.evaluation.rollout import Rollout
from sts_repro.joints import JOINTS
from sts_repro.logging.recording import recording
from sts_repro.model.population import Subject, perturb_segments, sample_population
from sts_repro.provenance import source_digest
from sts_repro.reference.trajectory import Reference
from sts_repro.report import uncertainty as study_report
from sts_repro.runs.controller import disturbance_from_config, missing_policies, run_controller
from sts_repro.runs.subject import Plants, build_reference, value_overrides
from sts_repro.task import SitToStandPhysics

logger = logging.getLogger(__name__)

CONFIG_NAME = "uncertainty"
"""The primary config a cell's config is composed from (``conf/uncertainty.yaml``)."""

SEARCHPATH = "hydra.searchpath="
"""The one Hydra override a cell's config keeps: a user's config directories."""

NOMINAL = "nominal"
"""The subject id of the config's own subject (``plant.subject``)."""

# The study's result columns but ``failed`` (the aggregate judges it against the bound),
# then what says which subject and disturbance the cell ran, and its key.
CELL_COLUMNS: tuple[str, ...] = tuple(c for c in study_report.RESULTS_COLUMNS if c != "failed") + (
    "height_m",
    "mass_kg",
    "disturbed_joint",
    "disturbed_sides",
    "magnitude_nm",
    "cell_key",
)
"""A cell CSV's columns: one row per joint (hip, knee, ankle, average)."""


class UncertaintyError(ValueError):
    """A bad study config or input (one line naming the key or file)."""


@dataclass(frozen=True)
class Level:
    """One level of an axis: its overrides and, for the population, a segment perturbation."""

    axis: str
    name: str
    overrides: tuple[str, ...]
    segment_perturbation: float = 0.0


@dataclass(frozen=True)
class Cell:
    """One rollout of the study."""

    level: Level
    controller: str
    subject: Subject | None  # None: the nominal subject
    seed: int | None

    @property
    def subject_id(self) -> str:
        return NOMINAL if self.subject is None else self.subject.subject_id

    def stem(self, cells_dir: Path) -> Path:
        """The cell's files without their suffix."""
        name = self.subject_id if self.seed is None else f"{self.subject_id}_seed{self.seed}"
        return cells_dir / self.level.axis / self.level.name / self.controller / name


# ------------------------------------------------------------------------- the study's config


def _key(*parts: str) -> str:
    return "uncertainty." + ".".join(parts)


def axis_levels(ucfg: Mapping) -> dict[str, list[Level]]:
    """``{axis: [Level, ...]}`` of ``uncertainty.axes``, in config order.

    Raises
    ------
    UncertaintyError
        For no axes, an axis without levels, a level without a name, overrides that are
        not a list, a repeated level name.
    """
    axes = ucfg["axes"]
    if not axes:
        raise UncertaintyError(f"{_key('axes')}: no axes")
    result = {}
    for axis, node in axes.items():
        levels = node.get("levels") if isinstance(node, Mapping) else None
        if not levels:
            raise UncertaintyError(f"{_key('axes', axis, 'levels')}: no levels")
        parsed = []
        for i, level in enumerate(levels):
            where = _key("axes", axis, f"levels[{i}]")
            if not isinstance(level, Mapping) or not level.get("name"):
                raise UncertaintyError(f"{where}: a level needs a name and overrides")
            overrides = level.get("overrides", [])
            if isinstance(overrides, str) or not isinstance(overrides, Sequence):
                raise UncertaintyError(f"{where}.overrides: expected a list of overrides")
            fraction = float(level.get("segment_perturbation", 0.0) or 0.0)
            if not 0 <= fraction < 1:
                raise UncertaintyError(f"{where}.segment_perturbation: must lie in [0, 1)")
            parsed.append(
                Level(str(axis), str(level["name"]), tuple(map(str, overrides)), fraction)
            )
        names = [level.name for level in parsed]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise UncertaintyError(f"{_key('axes', axis, 'levels')}: repeated name {repeated[0]}")
        result[str(axis)] = parsed
    return result


def controller_overrides(
    ucfg: Mapping, configured: Iterable[str] = ()
) -> dict[str, tuple[str, ...]]:
    """``{name: overrides}`` of ``uncertainty.controllers``, then every name of
    ``configured`` (the keys of ``controllers``) not among them, with no overrides: a
    controller added to the set (``+controller@controllers.<name>=<name>``) joins the study."""
    entries = ucfg["controllers"]
    if not entries:
        raise UncertaintyError(f"{_key('controllers')}: no controllers")
    result = {}
    for i, entry in enumerate(entries):
        if not isinstance(entry, Mapping) or not entry.get("name"):
            raise UncertaintyError(f"{_key('controllers')}[{i}]: needs a name and overrides")
        result[str(entry["name"])] = tuple(map(str, entry.get("overrides", []) or []))
    for name in configured:
        result.setdefault(str(name), ())
    return result


def axis_subjects(ucfg: Mapping, axis: str, level: Level) -> list[Subject | None]:
    """The subjects of ``axis`` at ``level``: ``[None]`` (the nominal subject) when its
    ``subjects`` is null, else the first ``subjects`` of the sampled population (with
    the level's segment perturbation, seeded by ``population.seed + 1``)."""
    count = ucfg["axes"][axis].get("subjects")
    if count is None:
        return [None]
    size = int(ucfg["population"]["size"])
    if size < 1:
        raise UncertaintyError(f"{_key('population', 'size')}: must be at least 1, got {size}")
    count = int(count)
    if not 1 <= count <= size:
        raise UncertaintyError(
            f"{_key('axes', axis, 'subjects')}: must be null or 1..population.size ({size}), "
            f"got {count}"
        )
    subjects = sample_population(ucfg["population"])[:count]
    if level.segment_perturbation:
        seed = int(ucfg["population"]["seed"]) + 1
        subjects = perturb_segments(subjects, level.segment_perturbation, seed)
    return list(subjects)


def cells_dir(cfg: DictConfig) -> Path:
    return Path(cfg.uncertainty.out_dir) / "cells"


# --------------------------------------------------------------------- composing a cell's config


def is_value_override(override: str) -> bool:
    """``a.b=value`` (a key's value), as opposed to a config group choice (``friction=x``,
    ``+group@package=x``), which needs the config composed again."""
    key = override.split("=", 1)[0]
    return not key.startswith(("+", "~")) and "." in key and "@" not in key and "/" not in key


def group_choice(override: str) -> tuple[str, str] | None:
    """``(group, option)`` of a plain config group choice ``group=option`` (no ``+``,
    ``~``, package or nesting), else ``None``."""
    key, _, option = override.partition("=")
    if not option or not re.fullmatch(r"[A-Za-z_]\w*", key) or not re.fullmatch(r"[\w.-]+", option):
        return None
    return key, option


class CellConfigs:
    """Composes cells' configs: the primary config with the job's own overrides and a
    cell's config group choices (``friction=x``, ``+group@package=x``), once per distinct
    set of choices; :meth:`cell_config` sets the cell's values on it.

    A level's plain group choice (``friction=geared``) whose group the job's overrides
    leave alone selects that group's node and nothing else, so its node is composed on
    its own (``friction/geared``, a tenth of the primary config's time) and swapped into
    the config composed without it; a test checks every level of the default study
    against its full composition.
    """

    def __init__(self, base_overrides: Sequence[str]):
        # Hydra's own overrides but the search path, where a user's config files are found.
        self.base = [
            o for o in base_overrides if not o.startswith("hydra") or o.startswith(SEARCHPATH)
        ]
        self._composed: dict[tuple[str, ...], DictConfig] = {}
        self._nodes: dict[tuple[str, str], dict | None] = {}

    def composed(self, overrides: Sequence[str]) -> DictConfig:
        groups = tuple(o for o in overrides if not is_value_override(o))
        if groups not in self._composed:
            try:
                self._composed[groups] = compose(
                    config_name=CONFIG_NAME, overrides=[*self.base, *groups]
                )
            except HydraException as error:
                first = str(error).strip().splitlines()[0] if str(error).strip() else ""
                raise UncertaintyError(f"overrides {list(groups)}: {first}") from None
        return self._composed[groups]

    def group_node(self, override: str) -> dict | None:
        """The node a plain group choice ``group=option`` gives its group, composed on its
        own; ``None`` when the job's overrides touch the group or it does not compose so
        (the choice is then composed with the primary config, which names what is wrong)."""
        choice = group_choice(override)
        if choice is None:
            return None
        group, option = choice
        if any(o.lstrip("+~").split("=")[0].split(".")[0] == group for o in self.base):
            return None
        if choice not in self._nodes:
            try:
                searchpath = [o for o in self.base if o.startswith(SEARCHPATH)]
                node = compose(config_name=f"{group}/{option}", overrides=searchpath)
                self._nodes[choice] = OmegaConf.to_container(node[group])
            except (HydraException, KeyError, AttributeError):
                self._nodes[choice] = None
        return self._nodes[choice]

    @contextmanager
    def cell_config(
        self, level: Level, subject: Subject | None, controller_overrides: Sequence[str]
    ) -> Iterator[DictConfig]:
        """The config of a cell of ``level`` and ``subject`` (the subject's plant overrides
        follow the level's) inside the ``with`` block."""
        nodes = {o: self.group_node(o) for o in level.overrides}
        composed = [o for o in level.overrides if nodes[o] is None]
        cfg = self.composed([*controller_overrides, *composed])
        with ExitStack() as stack:
            for override, node in nodes.items():
                if node is not None:
                    stack.enter_context(swapped_node(cfg, group_choice(override)[0], node))
            values = [o for o in [*controller_overrides, *level.overrides] if is_value_override(o)]
            stack.enter_context(value_overrides(cfg, values))
            subject_overrides = [] if subject is None else subject.plant_overrides(cfg.plant)
            stack.enter_context(value_overrides(cfg, subject_overrides))
            yield cfg


@contextmanager
def swapped_node(cfg: DictConfig, key: str, node: Mapping) -> Iterator[DictConfig]:
    """``cfg`` with its node ``key`` replaced by ``node`` inside the ``with`` block."""
    old = OmegaConf.to_container(cfg[key])
    OmegaConf.update(cfg, key, node, merge=False)
    try:
        yield cfg
    finally:
        OmegaConf.update(cfg, key, old, merge=False)


@functools.cache
def _source_digest() -> str:
    return source_digest()


def config_key(cfg: DictConfig) -> str:
    """SHA-256 of what a cell's result depends on in its config: the composed config
    without the study's own node, Hydra's and logging, plus the series rate and the
    package's source."""
    plain = OmegaConf.to_container(cfg, resolve=True)
    for node in ("uncertainty", "hydra", "logging"):
        plain.pop(node, None)
    digest = hashlib.sha256(json.dumps(plain, sort_keys=True, default=str).encode())
    digest.update(f"{cfg.uncertainty.series_rate_hz}|{_source_digest()}".encode())
    return digest.hexdigest()


def cell_key(config_digest: str, cell: Cell, controller_cfg: DictConfig) -> str:
    """The cell's key: its config's (:func:`config_key`), its controller and seed and,
    for a seeded controller, the content of its policy file."""
    digest = hashlib.sha256(f"{config_digest}|{cell.controller}|{cell.seed}".encode())
    if cell.seed is not None:
        policy = str(controller_cfg.scheduler.policy_path).format(seed=cell.seed)
        digest.update(Path(policy).read_bytes())
    return digest.hexdigest()


def cell_done(stem: Path, key: str) -> bool:
    """The cell's CSV exists and holds ``key`` (written last, atomically)."""
    path = stem.with_suffix(".csv")
    if not path.exists():
        return False
    try:
        keys = pd.read_csv(path, usecols=["cell_key"])["cell_key"]
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return False
    return len(keys) > 0 and bool((keys == key).all())


# ------------------------------------------------------------------------------ one cell


def cell_rows(rollout: Rollout, cell: Cell, cfg: DictConfig, key: str) -> pd.DataFrame:
    """The cell's rows of :data:`CELL_COLUMNS`: Table 4's metrics, the torque step and the
    subject's and disturbance's settings, per joint and their mean (``average``)."""
    error_deg = np.rad2deg(rollout.error)
    steps = torque_step_nm(rollout.torque)
    rows = []
    for j, joint in enumerate(JOINTS):
        values = tracking_metrics(error_deg[1:, :, j], rollout.torque[1:, :, j])
        rows.append({"joint": joint, **values, "torque_step_nm": float(steps[j])})
    metrics = [c for c in rows[0] if c != "joint"]
    rows.append({"joint": "average", **{m: float(np.mean([r[m] for r in rows])) for m in metrics}})
    disturbance = cfg.disturbance
    common = {
        "controller": cell.controller,
        "seed": cell.seed,
        "axis": cell.level.axis,
        "level": cell.level.name,
        "subject_id": cell.subject_id,
        "diverged": bool(rollout.diverged),
        "diverged_time_s": rollout.diverged_time_s,
        "height_m": float(cfg.plant.subject.height_m),
        "mass_kg": float(cfg.plant.subject.mass_kg),
        "disturbed_joint": disturbance.joint,
        "disturbed_sides": None if disturbance.joint is None else "+".join(disturbance.sides),
        "magnitude_nm": 0.0 if disturbance.joint is None else float(disturbance.magnitude_nm),
        "cell_key": key,
    }
    frame = pd.DataFrame([{**common, **row} for row in rows], columns=list(CELL_COLUMNS))
    return frame.astype({"seed": "Int64"})


REFERENCES_KEPT = 256
"""Subjects' references :func:`subject_reference` keeps: more than a population axis has
(subjects x levels), for the next job of the same launcher worker."""


SUBJECT_REFERENCE_NODES = ("plant", "reference", "evaluation")
"""The config nodes a subject's reference is built from."""


def subject_reference(cfg: DictConfig) -> Reference:
    """The reference of ``cfg.reference`` built on ``cfg.plant`` (the subject's), cut to
    ``cfg.evaluation.duration_s``.

    Built once per distinct ``plant``, ``reference`` and ``evaluation`` node in a process
    (the last :data:`REFERENCES_KEPT`), from those nodes' resolved values, as
    :func:`~sts_repro.model.builder.model_xml` keeps the plants' MJCF: every controller's
    job runs the same subjects, and a launcher's worker runs job after job.
    """
    # Unsorted keys: the plant's entries in their order are the model's bodies.
    nodes = [OmegaConf.to_container(cfg[n], resolve=True) for n in SUBJECT_REFERENCE_NODES]
    return _subject_reference(json.dumps(nodes))


@functools.lru_cache(maxsize=REFERENCES_KEPT)
def _subject_reference(key: str) -> Reference:
    plant, reference, evaluation = json.loads(key)
    built, _ = build_reference(OmegaConf.create({"plant": plant, "reference": reference}))
    try:
        return built.head(evaluation["duration_s"])
    except ValueError as error:
        raise UncertaintyError(f"evaluation.{error}") from None


def run_cell(
    cfg: DictConfig,
    cell: Cell,
    controller_cfg: DictConfig,
    reference: Reference,
    stem: Path,
    key: str,
    physics: SitToStandPhysics | None = None,
) -> pd.DataFrame:
    """Run one cell (on ``physics``, the plant of ``cfg``, when given) and write its
    ``.npz``, then its ``.csv`` (with ``key``); returns its rows."""
    single = copy.deepcopy(controller_cfg)
    if cell.seed is not None:
        single.scheduler.seeds = [cell.seed]
    disturbance = disturbance_from_config(cfg.disturbance)
    (rollout,) = run_controller(cfg, single, reference, disturbance, physics)
    rows = cell_rows(rollout, cell, cfg, key)
    stride = max(1, round(1.0 / (float(cfg.uncertainty.series_rate_hz) * reference.dt_s)))
    rollout.every(stride).to_npz(stem.with_suffix(".npz"))
    write_csv(stem.with_suffix(".csv"), rows)
    return rows


# ------------------------------------------------------------------------------ one job


def run_cells(
    cfg: DictConfig,
    level: Level,
    name: str,
    subject: Subject | None,
    plants: Plants,
    counts: dict[str, Any],
) -> None:
    """The cells of one level, controller and subject (one per TD3 seed) on the cell's
    config ``cfg``, skipping the finished ones; ``plants`` keeps the compiled plants."""
    if name not in cfg.controllers:
        raise UncertaintyError(
            f"{_key('controllers')}: {name} is not in `controllers` after its overrides"
        )
    controller_cfg = cfg.controllers[name]
    missing = missing_policies(controller_cfg)
    if missing:
        counts["no_policy"] += 1
        logger.info("%s: skipped, no trained policy (%s)", name, missing[0])
        return
    scheduler = controller_cfg.get("scheduler")
    seeds = [None] if scheduler is None else [int(s) for s in scheduler.seeds]
    digest = config_key(cfg)
    for seed in seeds:
        cell = Cell(level, name, subject, seed)
        stem = cell.stem(cells_dir(cfg))
        key = cell_key(digest, cell, controller_cfg)
        if cell_done(stem, key):
            counts["skipped"] += 1
            continue
        started = time.perf_counter()
        reference = subject_reference(cfg)
        physics = plants.get(cfg, reference.seated_posture_deg())
        rows = run_cell(cfg, cell, controller_cfg, reference, stem, key, physics)
        counts["rollout_s"] += time.perf_counter() - started
        counts["run"] += 1
        counts["diverged"] += int(rows["diverged"].iloc[0])


def run(cfg: DictConfig, base_overrides: Sequence[str] = ()) -> dict[str, Any]:
    """One job: every cell of ``uncertainty.axis`` x ``uncertainty.controller`` not yet done.

    ``base_overrides`` are the job's own overrides (the command line's), composed into
    every cell's config. Returns the counts of cells run and skipped and the wall time
    of the rollouts.
    """
    ucfg = cfg.uncertainty
    levels = axis_levels(ucfg)
    controllers = controller_overrides(ucfg, cfg.controllers)
    axis, name = ucfg.axis, ucfg.controller
    if axis is None or str(axis) not in levels:
        raise UncertaintyError(f"{_key('axis')}={axis!r}: expected one of {', '.join(levels)}")
    if name is None or str(name) not in controllers:
        raise UncertaintyError(
            f"{_key('controller')}={name!r}: expected one of {', '.join(controllers)}"
        )
    axis, name = str(axis), str(name)
    configs = CellConfigs(base_overrides)
    compiled = Plants()
    counts = {"run": 0, "skipped": 0, "no_policy": 0, "rollout_s": 0.0, "diverged": 0}
    plants = [(level, s) for level in levels[axis] for s in axis_subjects(ucfg, axis, level)]
    # One bar per job (a process of the launcher); disable=None: none off a terminal.
    for level, subject in tqdm(plants, desc=f"{axis} / {name}", unit="plant", disable=None):
        with configs.cell_config(level, subject, controllers[name]) as cfg_cell:
            run_cells(cfg_cell, level, name, subject, compiled, counts)
    logger.info(
        "%s / %s: %d cells run (%.1f s of rollouts, %d diverged), %d already done",
        axis,
        name,
        counts["run"],
        counts["rollout_s"],
        counts["diverged"],
        counts["skipped"],
    )
    return counts


# ------------------------------------------------------------------------------ aggregate

_CELL_NAME = re.compile(r"^(?P<subject>.+?)(?:_seed(?P<seed>\d+))?$")


def planned_cell_files(cfg: DictConfig) -> list[Path]:
    """The cell CSVs present for the study as configured (its axes, levels, controllers
    and subjects; every seed found), in config order."""
    ucfg = cfg.uncertainty
    files = []
    for axis, levels in axis_levels(ucfg).items():
        for level in levels:
            subject_ids = [
                NOMINAL if s is None else s.subject_id for s in axis_subjects(ucfg, axis, level)
            ]
            for controller in controller_overrides(ucfg, cfg.controllers):
                folder = cells_dir(cfg) / axis / level.name / controller
                found = {}
                for path in folder.glob("*.csv"):
                    match = _CELL_NAME.match(path.stem)
                    if match and match["subject"] in subject_ids:
                        found[(subject_ids.index(match["subject"]), int(match["seed"] or -1))] = (
                            path
                        )
                files += [found[k] for k in sorted(found)]
    return files


def write_recording(path: Path, summary: pd.DataFrame, application_id: str) -> Path:
    """``uncertainty.rrd``: per axis a tab, the median RMSE (deg) of every controller
    against the level's index on the ``level`` timeline."""
    axes = list(dict.fromkeys(summary["axis"]))
    tabs = [
        rrb.TimeSeriesView(origin=f"/uncertainty/{axis}", name=f"{axis}: median RMSE (deg)")
        for axis in axes
    ]
    with recording(
        path, blueprint=rrb.Blueprint(rrb.Tabs(*tabs)), application_id=application_id
    ) as rec:
        for (axis, controller), group in summary.groupby(["axis", "controller"], sort=False):
            entity = f"/uncertainty/{axis}/{controller}"
            rec.log(entity, rr.SeriesLines(names=controller), static=True)
            rec.send_columns(
                entity,
                indexes=[rr.TimeColumn("level", sequence=np.arange(len(group)))],
                columns=rr.Scalars.columns(scalars=group["rmse_median_deg"].to_numpy(float)),
            )
    return path


def aggregate(cfg: DictConfig) -> dict[str, Any]:
    """Gather the cells into ``results.csv``, Table 11, the failure magnitudes, the
    figures, ``study.json`` (the rule's settings and the counts) and the recording."""
    ucfg = cfg.uncertainty
    out_dir = Path(ucfg.out_dir)
    files = planned_cell_files(cfg)
    if not files:
        raise UncertaintyError(f"{cells_dir(cfg)}: no cells of the configured study")
    cells = pd.concat([pd.read_csv(f, dtype={"seed": "Int64"}) for f in files], ignore_index=True)
    results = study_report.with_failure(
        cells.drop(columns=["cell_key"]), float(ucfg.failure.rmse_bound_deg)
    )
    first = list(study_report.RESULTS_COLUMNS)
    results = results[[*first, *(c for c in results.columns if c not in first)]]
    write_csv(out_dir / "results.csv", results)
    rule = OmegaConf.to_container(ucfg.verdict, resolve=True)
    study = {
        "failure": OmegaConf.to_container(ucfg.failure, resolve=True),
        "verdict": rule,
        "n_rollouts": len(files),
        "rollouts_per_axis": {
            axis: int(n)
            for axis, n in results[results["joint"] == "average"]
            .groupby("axis", sort=False)
            .size()
            .items()
        },
    }
    write_json(out_dir / "study.json", study)
    written = study_report.write_outputs(results, out_dir, rule)
    if cfg.logging.enabled:
        summary = study_report.level_summary(results)
        written.append(
            write_recording(
                Path(cfg.paths.rerun_dir) / "uncertainty.rrd",
                summary,
                str(cfg.logging.application_id),
            )
        )
    logger.info("%s", (out_dir / "table11.md").read_text())
    return {"results": results, "study": study, "written": written}
