"""The report stage: ``artifacts/report/REPORT.md`` from the other stages' artifacts.

Reads (paths from the ``paths`` config group):

- required: ``<evaluation_dir>/metrics.csv``; without it the stage fails with one line
  naming the file and writes no REPORT.md;
- optional: ``<evaluation_dir>/<run>.npz`` (Figs. 9-12), ``<sweep_dir>/robustness.csv``
  (Table 10, sweep figure, claim 4, the implied stiffness of the units section),
  ``<reference_dir>/reference.npz`` (the torque floor: Table 8's "required" rows by
  inverse dynamics on the ``plant`` config's plant, claim 3),
  ``<training_dir>/seed_<k>/training_curve.csv`` (Fig. 14), every ``timing.json``
  under ``artifacts_dir`` (config, packages, wall time of each stage) and
  ``<artifacts_dir>/.stamps/<stage>.json`` (the whole-stage wall time measured by
  ``make reproduce``), and the recording of the ``recording`` config node (the shared
  OpenSim recording: the 10 s normalisation finding, :mod:`sts_repro.report.recording`).
  A missing optional artifact is stated in its section.

Writes ``<report_dir>/REPORT.md`` last (atomically), after its tables
(``table8.md``, ``table8.tex``, ``td3_improvement.{csv,md}``, ``table10.md``) and
figures (``figures/*.png|pdf``); Table 9 also goes to ``<evaluation_dir>`` as
``td3_improvement.{csv,md}``. Every table and figure is rebuilt from the data
artifacts, so the report never shows a stale copy.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from omegaconf import DictConfig, OmegaConf

from sts_repro.artifacts import write_text
from sts_repro.provenance import package_versions, read_stamps
from sts_repro.reference.io import ReferenceDataError, load_reference, load_reference_meta
from sts_repro.report import claims, figures, paper, ranking, stiffness, tables
from sts_repro.report.recording import normalisation_section
from sts_repro.report.rises import mean_over_rises
from sts_repro.report.tables import ReportInputError
from sts_repro.report.torque_floor import torque_floor
from sts_repro.report.uncertainty import prepare_results, uncertainty_section
from sts_repro.task import SitToStandPhysics

STAGE_ORDER: tuple[str, ...] = ("reference", "train", "evaluate", "sweep", "report", "bench")


class MissingArtifactError(ReportInputError):
    """A required artifact does not exist (the message names the file)."""


def read_csv(path: Path) -> pd.DataFrame:
    try:
        return pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
        raise ReportInputError(f"{path}: not a readable CSV ({error})") from None


def read_timings(artifacts_dir: Path, exclude: Path | None = None) -> list[dict]:
    """Every ``timing.json`` under ``artifacts_dir`` (except under ``exclude``), each
    with a ``file`` key (its path relative to ``artifacts_dir``), in stage order."""
    records = []
    for path in sorted(artifacts_dir.rglob("timing.json")):
        if exclude is not None and path.is_relative_to(exclude):
            continue
        try:
            record = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise ReportInputError(f"{path}: not valid JSON ({error})") from None
        if not isinstance(record, dict) or "wall_time_s" not in record:
            raise ReportInputError(f"{path}: missing key 'wall_time_s'")
        record["file"] = str(path.relative_to(artifacts_dir))
        records.append(record)

    def order(record: dict) -> tuple[int, str]:
        stage = str(record.get("stage", "")).split()[0] if record.get("stage") else ""
        rank = STAGE_ORDER.index(stage) if stage in STAGE_ORDER else len(STAGE_ORDER)
        return rank, record["file"]

    return sorted(records, key=order)


SMOKE_NOTICE = (
    "**Smoke run** (`make smoke`): every stage ran end to end at a tiny budget (short "
    "rollouts, two episodes, one seed, few levels). Its numbers show that the pipeline "
    "runs; they reproduce nothing.\n\n"
)

# ---------------------------------------------------------------------------- sections


def _figure_links(paths: Mapping[str, list[Path]], report_dir: Path, captions: Mapping[str, str]):
    lines = []
    for name, files in paths.items():
        png = next(p for p in files if p.suffix == ".png")
        pdf = next(p for p in files if p.suffix == ".pdf")
        rel_png = png.relative_to(report_dir).as_posix()
        rel_pdf = pdf.relative_to(report_dir).as_posix()
        caption = captions.get(name, name)
        lines.append(f"![{caption}]({rel_png})\n\n*{caption}* ([PDF]({rel_pdf}))\n")
    return "\n".join(lines)


_CAPTIONS = {
    "fig09_hip_tracking": "Fig. 9. Hip joint angle tracking (a) and tracking error (b).",
    "fig10_knee_tracking": "Fig. 10. Knee joint angle tracking (a) and tracking error (b).",
    "fig11_ankle_tracking": "Fig. 11. Ankle joint angle tracking (a) and tracking error (b).",
    "fig12_torques": "Fig. 12. Control torque per joint: (a) hip, (b) knee, (c) ankle.",
    "fig13_rmse_radar": "Fig. 13. RMSE per joint for every controller.",
    "fig14_training_convergence": "Fig. 14. TD3 training convergence per joint, all seeds.",
    "fig_schedule": "The learned gain schedule: the scales of k1, k2, K_r over the rise per "
    "joint (seed mean, range shaded; 1 = Table 5's gains).",
    "sweep_rmse": "Robustness: RMSE of the disturbed joint against the disturbance magnitude.",
}


def _seeds_section(metrics: pd.DataFrame, robustness, curves, timings) -> str:
    lines = []
    trained = sorted(int(s) for s in curves["seed"].unique()) if len(curves) else []
    evaluated = sorted(int(s) for s in tables.seed_rows(metrics)["seed"].unique())
    lines.append(f"- TD3 seeds with a training curve: {', '.join(map(str, trained)) or 'none'}")
    lines.append(f"- TD3 seeds evaluated (metrics.csv): {', '.join(map(str, evaluated)) or 'none'}")
    if robustness is not None:
        swept = sorted(int(s) for s in robustness["seed"].dropna().unique())
        lines.append(f"- TD3 seeds in the sweep: {', '.join(map(str, swept)) or 'none'}")
    for record in timings:
        config = record.get("config") or {}
        if isinstance(config, dict) and "seed" in config:
            lines.append(f"- `{record['file']}`: config `seed={config['seed']}`")
    return "\n".join(lines) + "\n"


def _timing_section(timings: list[dict], stamps: dict[str, float], report_s: float) -> str:
    rows = [
        [str(r.get("stage", "?")), f"`{r['file']}`", f"{float(r['wall_time_s']):.1f}"]
        for r in timings
    ]
    rows.append(["report", "(this run, up to writing REPORT.md)", f"{report_s:.1f}"])
    text = (
        "In-process wall time of each stage run (its `timing.json`; for multirun stages one "
        "file per job or per aggregation, not the whole multirun):\n\n"
    )
    text += tables.markdown_table(["Stage", "Record", "Wall time (s)"], rows, left=2)
    if stamps:
        stamp_rows = [
            [s, f"{stamps[s]:.1f}", f"{stamps[s] / 60:.1f}"]
            for s in sorted(
                stamps, key=lambda s: (STAGE_ORDER.index(s) if s in STAGE_ORDER else 99, s)
            )
        ]
        text += "\nWhole-stage wall time of the last `make reproduce` run of each stage:\n\n"
        text += tables.markdown_table(["Stage", "Wall time (s)", "(min)"], stamp_rows)
    else:
        text += "\nNo `make reproduce` stage stamps (`artifacts/.stamps/`) were found.\n"
    return text


def _packages_section(timings: list[dict], current: dict[str, str]) -> str:
    names = list(current)
    for record in timings:
        names += [n for n in (record.get("packages") or {}) if n not in names]
    header = ["Package", "report (now)", *(f"`{r['file']}`" for r in timings)]
    rows = []
    for name in names:
        row = [name, current.get(name, "—")]
        row += [str((r.get("packages") or {}).get(name, "—")) for r in timings]
        rows.append(row)
    return tables.markdown_table(header, rows, left=len(header))


def _configs_section(timings: list[dict], own: dict) -> str:
    blocks = []
    for title, config in [
        *((f"`{r['file']}`", r.get("config")) for r in timings),
        ("report (this run)", own),
    ]:
        if config is None:
            body = "(no config recorded)"
        else:
            body = "```yaml\n" + OmegaConf.to_yaml(OmegaConf.create(config)) + "```"
        blocks.append(f"<details><summary>{title}</summary>\n\n{body}\n\n</details>\n")
    return "\n".join(blocks)


def read_torque_floor(cfg: DictConfig, reference_path: Path) -> pd.DataFrame | None:
    """The torque floor's rows (:mod:`sts_repro.report.torque_floor`) on the ``plant``
    config's plant seated at the reference's start; ``None`` without a reference."""
    if not reference_path.exists():
        return None
    try:
        reference = load_reference(reference_path)
        seat_off = int(load_reference_meta(reference_path)["seat_off_index"])
    except (ReferenceDataError, KeyError, ValueError) as error:
        raise ReportInputError(f"{reference_path}: {error}") from None
    physics = SitToStandPhysics.from_config(cfg.plant, reference.seated_posture_deg())
    return torque_floor(physics, reference, seat_off).rows()


def _ablation_section(evaluation_dir: Path, report_dir: Path) -> str:
    """The ablation ladder and the estimator at work, as the evaluate stage wrote them."""
    section = "## The ablation ladder and the estimator at work\n\n"
    parts = [
        ("ablation.md", "the ablation ladder (`make evaluate` runs it beside Table 8)"),
        ("estimator.md", "the estimator lines"),
    ]
    for name, what in parts:
        path = evaluation_dir / name
        if path.exists():
            section += path.read_text() + "\n"
        else:
            section += f"Not evaluated: {what}, missing artifact `{path}`.\n\n"
    figure = evaluation_dir / "figures" / "fig_estimator.png"
    if figure.exists():
        section += f"![fig_estimator]({os.path.relpath(figure, report_dir)})\n"
    return section


def _units_section(robustness: pd.DataFrame | None, cfg: DictConfig, duration_s) -> str:
    text = "## The unit reading: the stiffness Table 10 implies\n\n"
    if robustness is None or duration_s is None:
        return text + "Not evaluated: needs `robustness.csv` and the reference.\n"
    fraction = float(cfg.disturbance.duration_s) / float(duration_s)
    table = stiffness.stiffness_table(robustness, fraction)
    return text + stiffness.stiffness_markdown(table, fraction)


def _ranking_section(
    metrics: pd.DataFrame,
    floor: pd.DataFrame | None,
    runs: list,
    robustness: pd.DataFrame | None,
    uncertainty_dir: Path,
    report_dir: Path,
) -> tuple[str, list[Path]]:
    """The ranking of every controller of ``metrics.csv`` (:mod:`sts_repro.report.ranking`)
    from the evaluation, the sweep and the uncertainty study's ``results.csv``; its
    section and the files written (``ranking.csv``, ``ranking.md``)."""
    results_path = uncertainty_dir / "results.csv"
    results = None
    if results_path.exists():
        results = prepare_results(read_csv(results_path), str(results_path))
    table = ranking.ranking(metrics, floor, ranking.torque_steps(runs), robustness, results)
    written = ranking.write_ranking(table, report_dir)
    missing = [
        f"`{path}`"
        for path, value in ((results_path, results), ("robustness.csv", robustness))
        if value is None
    ]
    note = f"Without {', '.join(missing)}: those columns read n/a.\n" if missing else ""
    return "## Ranking of every controller\n\n" + written[1].read_text() + note, written


# -------------------------------------------------------------------------------- run


@dataclass
class ReportInputs:
    """What the report reads: the artifacts under ``paths``, each None (or empty) when absent."""

    cfg: DictConfig
    metrics_path: Path
    metrics: pd.DataFrame
    ladder: pd.DataFrame | None  # the ablation rungs that are not among the evaluated five
    robustness_path: Path
    robustness: pd.DataFrame | None
    curves: pd.DataFrame
    runs: list
    timings: list[dict]
    reference_path: Path
    floor: pd.DataFrame | None
    metrics_by_rise: pd.DataFrame  # metrics.csv as written; ``metrics`` is its mean over rises

    @property
    def evaluation_dir(self) -> Path:
        return Path(self.cfg.paths.evaluation_dir)

    @property
    def training_dir(self) -> Path:
        return Path(self.cfg.paths.training_dir)

    @property
    def report_dir(self) -> Path:
        return Path(self.cfg.paths.report_dir)


def read_inputs(cfg: DictConfig) -> ReportInputs:
    """The artifacts the report reads.

    Raises
    ------
    MissingArtifactError
        When ``metrics.csv`` does not exist.
    """
    evaluation_dir = Path(cfg.paths.evaluation_dir)
    metrics_path = evaluation_dir / "metrics.csv"
    if not metrics_path.exists():
        raise MissingArtifactError(
            f"{metrics_path}: required artifact not found (run `make evaluate`)"
        )
    metrics_by_rise = tables.prepare_metrics(read_csv(metrics_path), str(metrics_path))
    # After `reference.opensim.rise=all` every rise has its rows; the paper's tables take
    # their mean (the interval over the rises is the evaluation's table8.md).
    metrics = mean_over_rises(metrics_by_rise)
    # The ablation ladder's rungs (evaluate's ablation.csv) join the claims' evidence:
    # C2 is decomposed along them. Table 8 and Table 9 keep the paper's five.
    ablation_path = evaluation_dir / "ablation.csv"
    ladder = None
    if ablation_path.exists():
        ladder = tables.prepare_metrics(read_csv(ablation_path), str(ablation_path))
        ladder = ladder[~ladder["controller"].isin(metrics["controller"].unique())]
    robustness_path = Path(cfg.paths.sweep_dir) / "robustness.csv"
    robustness = None
    if robustness_path.exists():
        robustness = tables.prepare_robustness(read_csv(robustness_path), str(robustness_path))
    curves = figures.read_training_curves(Path(cfg.paths.training_dir))
    runs = figures.load_runs(evaluation_dir)
    timings = read_timings(Path(cfg.paths.artifacts_dir), exclude=Path(cfg.paths.report_dir))
    reference_path = Path(cfg.paths.reference_dir) / "reference.npz"
    floor = read_torque_floor(cfg, reference_path)
    return ReportInputs(
        cfg,
        metrics_path,
        metrics,
        ladder,
        robustness_path,
        robustness,
        curves,
        runs,
        timings,
        reference_path,
        floor,
        metrics_by_rise,
    )


def _table8_section(inputs: ReportInputs, written: list, fig_paths: dict) -> str:
    """Table 8 and Figs. 9-13 (Fig. 13 alone without time series); appends what it writes."""
    metrics, floor, report_dir = inputs.metrics, inputs.floor, inputs.report_dir
    figure_dir = report_dir / "figures"
    written += tables.write_table8(metrics, report_dir, floor)
    t8_markdown, _ = tables.table8(metrics, floor)
    section = "## Table 8 and Figs. 9-13: tracking and torque\n\n" + t8_markdown
    rises = inputs.metrics_by_rise["rise"].dropna().nunique() if "rise" in metrics else 0
    if metrics is not inputs.metrics_by_rise:
        section += (
            f"\n\nThe rows are the means over the {rises} rises of a recording (the "
            "interval over the rises: the evaluation's `table8.md`). The proposed "
            "controller runs the policies trained on the default reference, not retrained "
            "on these rises: its rows test how they generalise."
        )
    section += "\nLaTeX: [table8.tex](table8.tex).\n\n"
    if inputs.runs:
        fig_paths.update(figures.evaluation_figures(inputs.runs, figure_dir, metrics))
        section += _figure_links(fig_paths, report_dir, _CAPTIONS)
    else:
        fig_paths["fig13_rmse_radar"] = figures.rmse_radar_figure(
            metrics, figure_dir / "fig13_rmse_radar"
        )
        section += (
            f"Figs. 9-12 not drawn: no time series (`*.npz`) in `{inputs.evaluation_dir}`.\n\n"
            + _figure_links(
                {"fig13_rmse_radar": fig_paths["fig13_rmse_radar"]}, report_dir, _CAPTIONS
            )
        )
    return section


def _table9_section(
    inputs: ReportInputs, written: list, fig_paths: dict
) -> tuple[str, pd.DataFrame | None]:
    """Table 9 (when the seeds ran) and Fig. 14 (when a curve exists), and Table 9's frame."""
    metrics, report_dir = inputs.metrics, inputs.report_dir
    section = "## Table 9 and Fig. 14: the TD3 gain scheduler\n\n"
    try:
        table9_frame, t9_markdown = tables.table9(metrics, str(inputs.metrics_path))
    except ReportInputError as error:
        table9_frame = None
        section += f"Table 9 not evaluated: {error}.\n\n"
    else:
        written += tables.write_table9(metrics, report_dir)
        written += tables.write_table9(metrics, inputs.evaluation_dir)
        section += t9_markdown + "\nCSV: [td3_improvement.csv](td3_improvement.csv).\n\n"
    if len(inputs.curves):
        name = "fig14_training_convergence"
        fig_paths[name] = figures.training_figure(inputs.curves, report_dir / "figures" / name)
        section += _figure_links({name: fig_paths[name]}, report_dir, _CAPTIONS)
    else:
        section += (
            f"Fig. 14 not drawn: no training curve (`{inputs.training_dir}/seed_<k>/"
            "training_curve.csv`; run `make train`).\n"
        )
    return section, table9_frame


def _table10_section(inputs: ReportInputs, written: list, fig_paths: dict) -> str:
    """Table 10 and the sweep figure, or why not."""
    robustness, report_dir = inputs.robustness, inputs.report_dir
    section = "## Table 10: robustness to external joint torques\n\n"
    if robustness is None:
        section += (
            f"Not evaluated: missing artifact `{inputs.robustness_path}` (run `make sweep`).\n"
        )
    else:
        written += tables.write_table10(robustness, report_dir)
        section += tables.table10(robustness) + "\n"
        fig_paths["sweep_rmse"] = figures.sweep_figure(
            robustness, report_dir / "figures" / "sweep_rmse"
        )
        section += _figure_links({"sweep_rmse": fig_paths["sweep_rmse"]}, report_dir, _CAPTIONS)
    return section


def _inconsistencies_section() -> str:
    notes = paper.inconsistencies()
    return (
        "## The paper's own inconsistencies\n\nFound by `sts_repro.report.paper.inconsistencies()` "
        "in the published values; our comparison uses each table's own numbers.\n\n"
        + "\n".join(f"- {n}" for n in notes)
        + "\n"
    )


def _setup_sections(inputs: ReportInputs, own_config: dict, report_s: float) -> list[str]:
    """Seeds, wall time per stage, package versions and each stage's config."""
    timings, artifacts_dir = inputs.timings, Path(inputs.cfg.paths.artifacts_dir)
    return [
        "## Reproduction setup\n",
        "### Seeds\n\n" + _seeds_section(inputs.metrics, inputs.robustness, inputs.curves, timings),
        "### Wall time per stage\n\n"
        + _timing_section(timings, read_stamps(artifacts_dir), report_s),
        "### Package versions\n\n" + _packages_section(timings, package_versions()),
        "### Exact config of each stage\n\n" + _configs_section(timings, own_config),
    ]


def _missing_artifacts(inputs: ReportInputs) -> list[str]:
    """The optional artifacts the report went without."""
    missing = [] if inputs.robustness is not None else [str(inputs.robustness_path)]
    if inputs.floor is None:
        missing.append(str(inputs.reference_path))
    if not len(inputs.curves):
        missing.append(f"{inputs.training_dir}/seed_<k>/training_curve.csv")
    if not inputs.runs:
        missing.append(f"{inputs.evaluation_dir}/<controller>.npz")
    return missing


def _header(missing: list[str], verdicts, tol: claims.Tolerance, smoke: bool) -> str:
    """The report's title (and, for ``smoke``, that it is a smoke run's), what it went
    without and the headline claims' verdicts."""
    return (
        "# Reproduction report\n\n"
        + (SMOKE_NOTICE if smoke else "")
        + "*Deep RL-Tuned Model-Free Adaptive Control for Lower-Limb Exoskeletons During "
        "Sit-to-Stand Transitions*, reproduced on a MuJoCo / dm-control plant. Every number "
        'in an "ours" column is computed from the artifacts; the paper\'s published values '
        'appear only in the columns labelled "paper".\n\n'
        + (
            f"Missing optional artifacts: {', '.join(f'`{m}`' for m in missing)}.\n\n"
            if missing
            else ""
        )
        + "## Headline claims: verdicts\n\n"
        + claims.verdicts_markdown(verdicts, tol)
    )


def run(cfg: DictConfig) -> dict:
    """Build the reproduction report; returns the paths written and the verdicts.

    Raises
    ------
    MissingArtifactError
        When ``metrics.csv`` does not exist (nothing is written).
    ReportInputError
        When an artifact is malformed (named in the message).
    """
    started = time.perf_counter()
    artifacts_dir = Path(cfg.paths.artifacts_dir)
    report_dir = Path(cfg.paths.report_dir)
    tol = claims.Tolerance.from_config(cfg.report.claims)
    inputs = read_inputs(cfg)
    written: list[Path] = []
    fig_paths: dict[str, list[Path]] = {}
    sections = [_table8_section(inputs, written, fig_paths)]
    table9_section, table9_frame = _table9_section(inputs, written, fig_paths)
    sections.append(table9_section)
    sections.append(_table10_section(inputs, written, fig_paths))

    duration_s = None
    if inputs.reference_path.exists():
        duration_s = float(load_reference(inputs.reference_path).t[-1])
    sections.append(_units_section(inputs.robustness, cfg, duration_s))
    sections.append(_ablation_section(inputs.evaluation_dir, report_dir))
    sections.append(normalisation_section(cfg.recording, cfg.plant))
    sections.append(uncertainty_section(artifacts_dir / "uncertainty", report_dir))
    ranking_text, ranking_files = _ranking_section(
        inputs.metrics_by_rise,
        inputs.floor,
        inputs.runs,
        inputs.robustness,
        artifacts_dir / "uncertainty",
        report_dir,
    )
    sections.insert(0, ranking_text)
    written += ranking_files

    metrics, ladder = inputs.metrics, inputs.ladder
    evidence = metrics if ladder is None else pd.concat([metrics, ladder], ignore_index=True)
    verdicts = claims.evaluate_claims(
        evidence,
        inputs.robustness,
        tol,
        str(inputs.metrics_path),
        str(inputs.robustness_path),
        inputs.floor,
    )
    sections.append(_inconsistencies_section())

    own_config = OmegaConf.to_container(cfg, resolve=True)
    setup = _setup_sections(inputs, own_config, time.perf_counter() - started)
    missing = _missing_artifacts(inputs)
    header = _header(missing, verdicts, tol, bool(cfg.report.smoke))
    document = "\n".join([header, *sections, *setup])
    report_path = write_text(report_dir / "REPORT.md", document)
    written.append(report_path)
    return {
        "report": report_path,
        "verdicts": verdicts,
        "table9": table9_frame,
        "figures": fig_paths,
        "written": written,
        "missing": missing,
        "wall_time_s": time.perf_counter() - started,
    }
