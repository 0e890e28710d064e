"""The evaluation stage: every configured controller over the reference on the plant.

Writes ``metrics.csv`` (Table 4's metrics per controller, seed and joint, and each
run's time with the feet's centre of pressure off their soles), one ``.npz`` record per
run (:meth:`~sts_repro.evaluation.rollout.Rollout.to_npz`), Table 8 beside the paper's
values (and Table 9 when the proposed controller ran over its seeds), Figs. 9-13, and
(when enabled) the rerun recording with an off-screen video per run. The plant starts
seated at the reference's first sample.

The ablation ladder (``ablation``, ``conf/controllers/ablation.yaml``) runs beside the
evaluated set when the whole set runs (no ``controller``, no ``evaluation.only``): a
rung named like one of ``controllers`` is that run, the others run here. Its rows go to
``ablation.csv`` and its table to ``ablation.md``/``.tex``, never to ``metrics.csv``, and
Table 8 holds the evaluated set only: the paper's five and any controller added to
``controllers`` (docs/controllers.md). Every run with an RBF network adds its estimator's
metrics (``estimator.csv``, ``estimator.md``: :mod:`sts_repro.report.estimator`) and
``figures/fig_estimator.png/pdf``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from sts_repro.artifacts import write_csv, write_text
from sts_repro.evaluation.metrics import (
    METRICS_CSV_COLUMNS,
    rollout_metrics,
    seed_mean_rows,
    t_interval,
)
from sts_repro.evaluation.rollout import Rollout, centre_of_pressure
from sts_repro.logging.rollout import write_evaluation_recording
from sts_repro.logging.video import render_rollout_video
from sts_repro.reference.trajectory import Reference
from sts_repro.report import paper
from sts_repro.report.estimator import estimator_figure, estimator_lines, estimator_table
from sts_repro.report.figures import evaluation_figures
from sts_repro.report.rises import write_rises_table8
from sts_repro.report.tables import fmt, markdown_table, write_table8, write_table9
from sts_repro.runs.controller import disturbance_from_config, missing_policies, run_controller
from sts_repro.runs.subject import EvaluationError, stage_references
from sts_repro.task import Disturbance, SitToStandPhysics

logger = logging.getLogger(__name__)


def selected_controllers(cfg: DictConfig) -> dict[str, DictConfig]:
    """``{name: config}``: the one ``controller`` chosen on the command line, or all of
    ``controllers`` (in their config order)."""
    if cfg.get("controller") is not None:
        return {cfg.controller.name: cfg.controller}
    chosen = dict(cfg.controllers)
    only = cfg.evaluation.only
    if only:
        unknown = sorted(set(only) - set(chosen))
        if unknown:
            raise EvaluationError(
                f"evaluation.only: unknown controller(s) {', '.join(unknown)}; "
                f"configured: {', '.join(chosen)}"
            )
        chosen = {name: chosen[name] for name in only}
    return chosen


def missing_inputs(controller_cfg: DictConfig) -> str | None:
    """Why a controller of a set cannot run yet (a trained policy or the tuned gain scales
    not written), or None."""
    missing = missing_policies(controller_cfg)
    if missing:
        return f"no trained policy ({missing[0]}); run `make train`"
    scales = controller_cfg.get("gain_scale")
    if isinstance(scales, str) and not Path(scales).exists():
        return f"no tuned gain scales ({scales}); run `make tune`"
    return None


def ablation_controllers(cfg: DictConfig) -> dict[str, DictConfig]:
    """``{name: config}`` of the ablation ladder, in its order; empty when one
    controller or a subset (``evaluation.only``) is evaluated, or without ``ablation``."""
    if cfg.get("ablation") is None or cfg.get("controller") is not None or cfg.evaluation.only:
        return {}
    return dict(cfg.ablation)


def evaluate_controllers(
    cfg: DictConfig,
    controllers: Mapping[str, DictConfig],
    reference: Reference,
    disturbance: Disturbance | None,
) -> tuple[list[dict], list[Rollout], dict[str, str]]:
    """Metric rows, runs and skipped controllers (name -> why) of a controller set."""
    rows, rollouts, skipped = [], [], {}
    for name, controller_cfg in controllers.items():
        why = missing_inputs(controller_cfg)
        if why:
            skipped[name] = why
            logger.info("%s: skipped, %s", name, why)
            continue
        t0 = time.perf_counter()
        runs = run_controller(cfg, controller_cfg, reference, disturbance)
        physics = SitToStandPhysics.from_config(cfg.plant, reference.seated_posture_deg(), cfg)
        runs = [replace(r, cop=centre_of_pressure(physics, r, disturbance)) for r in runs]
        per_run = [row for r in runs for row in rollout_metrics(r)]
        rows.extend(per_run)
        if runs[0].seed is not None:
            rows.extend(seed_mean_rows(per_run))
        rollouts.extend(runs)
        for r in runs:
            status = f"diverged at t = {r.diverged_time_s:.3f} s" if r.diverged else "ok"
            logger.info(
                "%s: %s (%.1f s); feet's centre of pressure off the soles %.2f s; "
                "trunk servo peak %.1f Nm",
                r.run_name,
                status,
                time.perf_counter() - t0,
                r.cop.seconds_outside,
                float(np.abs(r.trunk_torque[1:]).max()),
            )
    return rows, rollouts, skipped


def run(cfg: DictConfig) -> dict:
    """Evaluate the configured controllers; returns ``{"metrics": DataFrame, ...}``."""
    started = time.perf_counter()
    out_dir = Path(cfg.paths.evaluation_dir)
    recording, references = stage_references(cfg)
    disturbance = disturbance_from_config(cfg.disturbance)
    controllers = selected_controllers(cfg)
    if recording is not None:
        result = run_rises(cfg, controllers, references, disturbance, out_dir, recording)
        result["wall_time_s"] = time.perf_counter() - started
        return result
    reference = references[0][1]
    rows, rollouts, skipped = evaluate_controllers(cfg, controllers, reference, disturbance)
    if not rows:
        raise EvaluationError("no controller could be evaluated: " + "; ".join(skipped.values()))
    ladder = ablation_controllers(cfg)
    extra = {name: c for name, c in ladder.items() if name not in controllers}
    ladder_rows, ladder_runs, ladder_skipped = evaluate_controllers(
        cfg, extra, reference, disturbance
    )
    metrics = pd.DataFrame(rows, columns=list(METRICS_CSV_COLUMNS)).astype({"seed": "Int64"})
    write_csv(out_dir / "metrics.csv", metrics)
    for r in rollouts + ladder_runs:
        r.to_npz(out_dir / f"{r.run_name}.npz")
    result = {"metrics": metrics, "rollouts": rollouts, "skipped": skipped, "out_dir": out_dir}
    if ladder:
        ablation = pd.DataFrame(
            [row for row in rows if row["controller"] in ladder] + ladder_rows,
            columns=list(METRICS_CSV_COLUMNS),
        ).astype({"seed": "Int64"})
        result["ablation"] = ablation
        result["ablation_rollouts"] = ladder_runs
        result["skipped"] = {**skipped, **ladder_skipped}
        result["ablation_tables"] = write_ablation_table(ablation, list(ladder), out_dir)
    result.update(
        write_outputs(cfg, metrics, rollouts, out_dir, reference.seated_posture_deg(), ladder_runs)
    )
    result["wall_time_s"] = time.perf_counter() - started
    return result


def run_rises(
    cfg: DictConfig,
    controllers: Mapping[str, DictConfig],
    references: Sequence[tuple[int, Reference]],
    disturbance: Disturbance | None,
    out_dir: Path,
    recording: str,
) -> dict:
    """Every controller on every rise of a recording: ``metrics.csv`` with the ``rise``
    column, each rise's runs and Table 8 under ``rise_<k>/``, and the recording's Table
    8 over its rises (:mod:`sts_repro.report.rises`). The proposed controller runs the
    policies trained on the default reference: a test of how they generalise. The
    ablation ladder is not run per rise."""
    rows, rollouts, skipped = [], {}, {}
    for rise, reference in references:
        logger.info("rise %d of %s", rise, recording)
        rise_rows, runs, skipped = evaluate_controllers(cfg, controllers, reference, disturbance)
        if not rise_rows:
            why = "; ".join(skipped.values())
            raise EvaluationError(f"no controller could be evaluated: {why}")
        for row in rise_rows:
            row["rise"] = rise
        for r in runs:
            r.to_npz(out_dir / f"rise_{rise}" / f"{r.run_name}.npz")
        frame = pd.DataFrame(rise_rows, columns=list(METRICS_CSV_COLUMNS))
        write_table8(frame, out_dir / f"rise_{rise}")
        rows.extend(rise_rows)
        rollouts[rise] = runs
    metrics = pd.DataFrame(rows, columns=list(METRICS_CSV_COLUMNS)).astype(
        {"seed": "Int64", "rise": "Int64"}
    )
    write_csv(out_dir / "metrics.csv", metrics)
    tables = write_rises_table8(metrics, out_dir, recording)
    logger.info("%s", tables[-1].read_text())
    return {
        "metrics": metrics,
        "rollouts": rollouts,
        "skipped": skipped,
        "out_dir": out_dir,
        "tables": tables,
    }


def write_outputs(
    cfg: DictConfig,
    metrics: pd.DataFrame,
    rollouts: list[Rollout],
    out_dir: Path,
    seated_deg: Mapping,
    ladder_runs: Sequence[Rollout] = (),
):
    """Table 8 (the evaluated set, not the ladder), Figs. 9-13, the estimator's outputs of
    every run with an RBF network (``rollouts`` and ``ladder_runs``) and the rerun
    recording (on the plant seated at ``seated_deg``; videos of ``rollouts`` only);
    returns the paths written."""
    tables = write_table8(metrics, out_dir)
    logger.info("%s", tables[0].read_text())
    if metrics["seed"].notna().any() and "mfac" in set(metrics["controller"]):
        tables += write_table9(metrics, out_dir)
        logger.info("%s", tables[-1].read_text())
    figures = evaluation_figures(rollouts, out_dir / "figures", metrics=metrics)
    outputs = {"tables": tables, "figures": figures}
    rank = {name: i for i, name in enumerate(cfg.get("ablation") or ())}
    # The ladder's order first (a stable sort keeps the rest in the evaluated order).
    runs = sorted([*rollouts, *ladder_runs], key=lambda r: rank.get(r.controller, len(rank)))
    outputs.update(write_estimator_outputs(runs, out_dir))
    if cfg.logging.enabled:
        outputs.update(log_evaluation(cfg, rollouts, seated_deg, extra=ladder_runs))
    return outputs


def write_estimator_outputs(rollouts: Sequence[Rollout], out_dir: Path) -> dict:
    """``estimator.csv``, ``estimator.md`` (one line per controller) and
    ``figures/fig_estimator.png/pdf`` of the runs with an RBF network; nothing without."""
    with_rbf = [r for r in rollouts if r.estimate is not None]
    if not with_rbf:
        return {}
    table = estimator_table(with_rbf)
    lines = estimator_lines(table)
    for line in lines:
        logger.info("%s", line)
    text = "**The estimator at work (after seat-off).**\n\n" + "".join(
        f"- {line}\n" for line in lines
    )
    return {
        "estimator": [
            write_csv(out_dir / "estimator.csv", table),
            write_text(out_dir / "estimator.md", text),
        ],
        "estimator_figure": estimator_figure(with_rbf, out_dir / "figures" / "fig_estimator"),
        "estimator_lines": lines,
    }


ABLATION_METRICS: tuple[tuple[str, str], ...] = (
    ("rmse_deg", "RMSE (deg)"),
    ("peak_torque_nm", "peak torque (Nm)"),
)
"""The ablation table's metrics, each per joint and averaged."""


def ablation_cells(ablation: pd.DataFrame, order: Sequence[str]) -> tuple[list[str], list[list]]:
    """Header and rows of the ablation table: per rung (in ``order``, the ones that ran)
    RMSE and peak torque per joint and average (a seeded rung as mean ± the half-width
    of its Student-t 95 % confidence interval over its seeds), and the change of the
    average RMSE against the rung above and against ``rbf_mfac`` (the Table 5 gains every
    other RBF rung modifies; when in the ladder)."""
    header = ["Rung"]
    for _, title in ABLATION_METRICS:
        header += [f"{title} {joint}" for joint in (*paper.TABLE8_JOINTS,)]
    averages = {
        name: float(runs.loc[runs["joint"] == "average", "rmse_deg"].mean())
        for name, runs in (
            (name, _per_run(ablation[ablation["controller"] == name])) for name in order
        )
        if not runs.empty
    }
    base = averages.get("rbf_mfac")
    header += ["avg RMSE vs rung above"] + ([] if base is None else ["avg RMSE vs rbf_mfac"])
    rows, above = [], None
    for name in order:
        runs = ablation[ablation["controller"] == name]
        if runs.empty:
            continue
        seeded = runs[runs["seed"].notna()]
        per_run = _per_run(runs)
        cells = [name if seeded.empty else f"{name} ({seeded['seed'].nunique()} seeds)"]
        for metric, _ in ABLATION_METRICS:
            digits = 1 if metric.endswith("_nm") else 3
            for joint in paper.TABLE8_JOINTS:
                values = per_run.loc[per_run["joint"] == joint, metric].to_numpy(dtype=float)
                text = fmt(values.mean(), digits)
                low, high = t_interval(values)
                if np.isfinite(low):
                    text += f" ± {fmt(0.5 * (high - low), digits)}"
                cells.append(text)
        average = averages[name]
        if bool(runs["diverged"].any()):
            cells[0] += " (diverged)"
        cells.append(
            ""
            if above is None
            else f"{100 * (average - above[1]) / above[1]:+.0f} %" + f" (vs {above[0]})"
        )
        if base is not None:
            cells.append(f"{100 * (average - base) / base:+.0f} %")
        above = (name, average)
        rows.append(cells)
    return header, rows


def _per_run(runs: pd.DataFrame) -> pd.DataFrame:
    """A rung's per-run rows: its seeds' rows when it ran over seeds, else its own."""
    seeded = runs[runs["seed"].notna()]
    return seeded if not seeded.empty else runs


def write_ablation_table(ablation: pd.DataFrame, order: Sequence[str], out_dir: Path) -> list:
    """``ablation.csv`` (the rungs' metric rows), ``ablation.md`` and ``ablation.tex``."""
    header, rows = ablation_cells(ablation, order)
    title = (
        "**Ablation ladder: each rung adds one ingredient of the proposed controller.** "
        "A learned rung: mean ± the half-width of the Student-t 95 % confidence interval "
        "over its seeds."
    )
    markdown = f"{title}\n\n" + markdown_table(header, rows)
    columns = "l" + "r" * (len(header) - 1)

    def tex(cell: str) -> str:
        return str(cell).replace("_", "\\_").replace("%", "\\%").replace("±", "$\\pm$")

    latex = "\n".join(
        [
            "\\begin{table}[t]",
            "\\centering",
            "\\caption{Ablation ladder on our plant (mean $\\pm$ 95 \\% CI half-width, Student t "
            "over seeds, for the "
            "learned rung).}",
            f"\\begin{{tabular}}{{{columns}}}",
            "\\hline",
            " & ".join(tex(c) for c in header) + " \\\\",
            "\\hline",
            *(" & ".join(tex(c) for c in row) + " \\\\" for row in rows),
            "\\hline",
            "\\end{tabular}",
            "\\end{table}",
            "",
        ]
    )
    logger.info("%s", markdown)
    return [
        write_csv(out_dir / "ablation.csv", ablation),
        write_text(out_dir / "ablation.md", markdown),
        write_text(out_dir / "ablation.tex", latex),
    ]


def log_evaluation(
    cfg: DictConfig,
    rollouts: list[Rollout],
    seated_deg: Mapping,
    prefix: str = "evaluate",
    extra: Sequence[Rollout] = (),
) -> dict:
    """Off-screen videos of every run of ``rollouts`` and the rerun recording
    ``<prefix>.rrd`` of those and ``extra`` (without videos), on the plant seated at
    ``seated_deg`` (the reference's first sample)."""
    model = SitToStandPhysics.from_config(cfg.plant, seated_deg).model.ptr
    videos = {}
    if cfg.logging.video.enabled:
        settings = {k: v for k, v in cfg.logging.video.items() if k != "enabled"}
        for rollout in rollouts:
            path = Path(cfg.paths.video_dir) / f"{prefix}_{rollout.run_name}.mp4"
            videos[rollout.run_name] = render_rollout_video(model, rollout, path, **settings)
    recording = write_evaluation_recording(
        Path(cfg.paths.rerun_dir) / f"{prefix}.rrd",
        [*rollouts, *extra],
        model=model,
        videos=videos,
        prefix=prefix,
        scene_rate_hz=float(cfg.logging.scene_rate_hz),
        series_rate_hz=cfg.logging.series_rate_hz,
        application_id=str(cfg.logging.application_id),
    )
    return {"recording": recording, "videos": {k: v.path for k, v in videos.items()}}
