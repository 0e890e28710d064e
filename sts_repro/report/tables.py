"""Tables 8, 9 and 10 of the paper, ours beside the paper's published values.

Every number in our columns comes from the artifacts (``metrics.csv``,
``robustness.csv``); the paper's values (:mod:`sts_repro.report.paper`) only fill the
columns labelled "paper". The ratio column is ``ours / paper``, so 1 means agreement
and 2 means our value is twice the paper's.

A controller evaluated over several seeds (``seed`` set in its rows) shows the mean ±
the half-width of its 95 % confidence interval over its seeds (Student t, n - 1 degrees
of freedom), from :func:`~sts_repro.evaluation.metrics.seed_statistics`; a single seed
shows its value and "(1 seed, no CI)".

A run that diverged is not hidden behind a number: its cells read "diverged at t = x
s" (Table 8) or "diverged" (Table 10). A missing value prints as an em dash, never as
NaN.
"""

from __future__ import annotations

import math
import re
from collections.abc import Collection, Iterable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from sts_repro.artifacts import write_csv, write_text
from sts_repro.evaluation.metrics import (
    METRIC_COLUMNS,
    METRICS_CSV_COLUMNS,
    ROBUSTNESS_COLUMNS,
    seed_statistics,
)
from sts_repro.joints import JOINTS
from sts_repro.report import paper

METRICS_COLUMNS: tuple[str, ...] = tuple(
    c for c in METRICS_CSV_COLUMNS if c not in ("rise", "seed", "diverged_time_s", "cop_outside_s")
)
"""The columns of ``metrics.csv`` the report requires (``seed`` and ``diverged_time_s``
may be absent: no seeded rows, no times recorded; the report does not read the feet's
``cop_outside_s`` nor the ``rise`` of a recording's rises)."""
MISSING = "—"
# Decimals per unit: the paper prints degrees to 3 decimals and torques to 1-3.
_DIGITS = {"deg": 3, "nm": 3, "pct": 1}


class ReportInputError(ValueError):
    """An artifact the report reads is missing or malformed (the message names it)."""


# --------------------------------------------------------------------------- inputs


def _as_bool(values: pd.Series) -> pd.Series:
    """Booleans from a column read from CSV (bool, 0/1 or "True"/"False" strings)."""
    if values.dtype == bool:
        return values
    text = values.astype(str).str.strip().str.lower()
    known = {"true": True, "1": True, "1.0": True, "false": False, "0": False, "0.0": False}
    bad = sorted(set(text) - set(known) - {"nan", ""})
    if bad:
        raise ReportInputError(f"column 'diverged': not a boolean: {bad[0]!r}")
    return text.map(lambda v: known.get(v, False)).astype(bool)


def check_columns(frame: pd.DataFrame, required: Iterable[str], name: str) -> None:
    """Raise :class:`ReportInputError` naming the first required column ``frame`` lacks."""
    missing = [c for c in required if c not in frame.columns]
    if missing:
        raise ReportInputError(f"{name}: missing column {missing[0]!r}")


def _as_seed(values: pd.Series, name: str) -> pd.Series:
    """Integer seeds (``Int64``, missing where empty) from a column read from CSV."""
    blank = values.isna() | (values.astype(str).str.strip() == "")
    seeds = pd.to_numeric(values.where(~blank), errors="coerce")
    bad = values[~blank & (seeds.isna() | (seeds % 1 != 0))]
    if len(bad):
        raise ReportInputError(f"{name}: column 'seed': not an integer: {bad.iloc[0]!r}")
    return seeds.astype("Int64")


def prepare_metrics(metrics: pd.DataFrame, name: str = "metrics.csv") -> pd.DataFrame:
    """A validated copy of ``metrics.csv`` with ``seed`` integer (missing on the rows of
    a controller without seeds and on a seeded controller's mean rows), ``diverged``
    boolean and ``diverged_time_s`` float (NaN when not recorded)."""
    check_columns(metrics, METRICS_COLUMNS, name)
    frame = metrics.copy()
    seeds = frame["seed"] if "seed" in frame else pd.Series(np.nan, index=frame.index)
    frame["seed"] = _as_seed(seeds, name)
    frame["controller"] = frame["controller"].astype(str)
    frame["joint"] = frame["joint"].astype(str)
    frame["diverged"] = _as_bool(frame["diverged"])
    if "diverged_time_s" not in frame.columns:
        frame["diverged_time_s"] = np.nan
    frame["diverged_time_s"] = pd.to_numeric(frame["diverged_time_s"], errors="coerce")
    for column in METRIC_COLUMNS:
        frame[column] = pd.to_numeric(frame[column], errors="coerce")
    return frame


def prepare_robustness(robustness: pd.DataFrame, name: str = "robustness.csv") -> pd.DataFrame:
    """A validated copy of ``robustness.csv`` (``seed`` integer, missing for a
    controller without seeds)."""
    check_columns(robustness, ROBUSTNESS_COLUMNS, name)
    frame = robustness.copy()
    frame["controller"] = frame["controller"].astype(str)
    frame["disturbed_joint"] = frame["disturbed_joint"].astype(str)
    frame["joint"] = frame["joint"].astype(str)
    frame["magnitude_nm"] = pd.to_numeric(frame["magnitude_nm"], errors="raise").astype(float)
    frame["rmse_deg"] = pd.to_numeric(frame["rmse_deg"], errors="coerce")
    frame["peak_error_deg"] = pd.to_numeric(frame["peak_error_deg"], errors="coerce")
    frame["diverged"] = _as_bool(frame["diverged"])
    frame["seed"] = _as_seed(frame["seed"], name)
    return frame


def seed_rows(metrics: pd.DataFrame, controller: str | None = None) -> pd.DataFrame:
    """The per-seed rows of ``metrics`` (prepared), of ``controller`` if given."""
    keep = metrics["seed"].notna()
    if controller is not None:
        keep &= metrics["controller"] == controller
    return metrics[keep]


def controller_rows(metrics: pd.DataFrame) -> pd.DataFrame:
    """One row per controller and joint of ``metrics`` (prepared): a controller's own
    rows, and a seeded controller's mean over its seeds (the rows without a seed)."""
    return metrics[metrics["seed"].isna()]


def table_controllers(names: Iterable[str]) -> list[str]:
    """The paper's controllers in its order, then any other names found."""
    names = list(dict.fromkeys(names))
    extra = [n for n in names if n not in paper.CONTROLLERS]
    return [*paper.CONTROLLERS, *extra]


def label(controller: str) -> str:
    return paper.CONTROLLER_LABELS.get(controller, controller)


# ------------------------------------------------------------------------ formatting


def fmt(value: float | None, digits: int = 3) -> str:
    """``value`` to ``digits`` decimals; missing or non-finite values as an em dash."""
    if value is None or not math.isfinite(float(value)):
        return MISSING
    return f"{float(value):.{digits}f}"


CI_NOTE = "mean ± 95 % CI half-width over seeds (Student t, n - 1 degrees of freedom)"
"""How every learned cell is stated in the captions."""


def fmt_mean_ci(mean: float, half: float, n: int, digits: int = 3) -> str:
    """``mean ± half`` (the 95 % CI half-width) over ``n`` seeds (a row of
    :func:`~sts_repro.evaluation.metrics.seed_statistics`); one seed prints its value
    with "(1 seed, no CI)", none (or a non-finite mean) an em dash."""
    if n == 0 or not math.isfinite(float(mean)):
        return MISSING
    if n == 1 or not math.isfinite(float(half)):
        return f"{fmt(mean, digits)} (1 seed, no CI)" if n == 1 else fmt(mean, digits)
    return f"{float(mean):.{digits}f} ± {float(half):.{digits}f}"


def diverged_note(time_s: float | None) -> str:
    if time_s is None or not math.isfinite(float(time_s)):
        return "diverged (time not recorded)"
    return f"diverged at t = {float(time_s):.2f} s"


def ratio(ours: float | None, reference: float | None) -> float | None:
    """``ours / reference`` or ``None`` when either is missing or the reference is 0."""
    if ours is None or reference is None or not math.isfinite(float(ours)) or reference == 0:
        return None
    return float(ours) / float(reference)


def _digits(metric: str) -> int:
    return _DIGITS["nm"] if metric.endswith("_nm") else _DIGITS["deg"]


def markdown_table(
    header: Sequence[str],
    rows: Sequence[Sequence[str]],
    left: int = 1,
    text: Collection[int] = (),
) -> str:
    """A GitHub-flavoured Markdown table; the first ``left`` columns (labels) and the
    columns at the indices ``text`` are left-aligned, the others (numbers) right-aligned."""

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    align = [":--" if i < left or i in text else "--:" for i in range(len(header))]
    return "\n".join([line(header), line(align), *(line(r) for r in rows)]) + "\n"


def _latex_cell(text: str) -> str:
    text = str(text)
    for old, new in (("\\", "\\textbackslash{}"), ("&", "\\&"), ("%", "\\%"), ("_", "\\_")):
        text = text.replace(old, new)
    text = text.replace("±", "$\\pm$").replace(MISSING, "--")
    text = re.sub(r"t = ([0-9.]+) s", r"$t = \1$~s", text)
    return text


# --------------------------------------------------------------------------- Table 8


REQUIRED_LABEL = "Required (inverse dynamics)"
"""Table 8's row of the torque the reference needs (:mod:`sts_repro.report.torque_floor`)."""


def _required_cells(required: pd.DataFrame) -> list[list[str]]:
    rows = []
    for r in required.to_dict("records"):
        cells = [REQUIRED_LABEL, str(r["joint"]).capitalize()]
        for metric in paper.TABLE8_METRICS:
            value = r.get(metric)
            cells += [fmt(value, _digits(metric)), MISSING, MISSING]
        rows.append(cells)
    return rows


def _table8_cells(
    frame: pd.DataFrame, required: pd.DataFrame | None = None
) -> tuple[list[str], list[list[str]]]:
    """Header and rows of Table 8 as plain text (shared by Markdown and LaTeX)."""
    header = ["Controller", "Joint"]
    for metric in paper.TABLE8_METRICS:
        header += [f"{paper.METRIC_LABELS[metric]} ours", "paper", "ratio"]
    spread = seed_statistics(
        seed_rows(frame), paper.TABLE8_METRICS, by=("controller", "joint")
    ).set_index(["controller", "joint", "metric"])
    frame = controller_rows(frame)
    rows = []
    for controller in table_controllers(frame["controller"]):
        ours = frame[frame["controller"] == controller].set_index("joint")
        joints = list(paper.TABLE8_JOINTS)
        joints += [j for j in ours.index if j not in joints]
        for joint in joints:
            reference = paper.TABLE8.get((controller, joint))
            if reference is None and joint not in ours.index:
                continue
            cells = [label(controller), joint.capitalize()]
            row = ours.loc[joint] if joint in ours.index else None
            if isinstance(row, pd.DataFrame):
                raise ReportInputError(
                    f"metrics.csv: duplicate rows for controller {controller!r}, joint {joint!r}"
                )
            for metric in paper.TABLE8_METRICS:
                published = None if reference is None else reference[metric]
                digits = _digits(metric)
                if row is None:
                    cells += ["not run", fmt(published, digits), MISSING]
                    continue
                if (controller, joint, metric) in spread.index:
                    stats = spread.loc[(controller, joint, metric)]
                    value = fmt_mean_ci(stats["mean"], stats["ci95_half"], stats["n"], digits)
                else:
                    value = fmt(row[metric], digits)
                r = ratio(row[metric], published)
                ratio_text = MISSING if r is None else f"{r:.2f}"
                if bool(row["diverged"]):
                    note = diverged_note(row["diverged_time_s"])
                    value, ratio_text = f"{value}, {note}", note
                cells += [value, fmt(published, digits), ratio_text]
            rows.append(cells)
    if required is not None:
        rows += _required_cells(required)
    return header, rows


def table8(metrics: pd.DataFrame, required: pd.DataFrame | None = None) -> tuple[str, str]:
    """Table 8: RMSE, peak error, RMS and peak torque per controller and joint.

    Parameters
    ----------
    metrics : the rows of ``metrics.csv`` (``controller, [seed,] joint, rmse_deg,
        mae_deg, peak_error_deg, rms_torque_nm, peak_torque_nm, diverged[,
        diverged_time_s]``). Per-seed rows are not rows of this table; a seeded
        controller's row is the mean ± 95 % CI half-width (Student t) over its seeds.

    Returns
    -------
    (markdown, latex) : the same table twice. Each metric has three columns: ours,
        the paper's, and ``ours / paper``. A controller of the paper that was not run
        keeps the paper's values with "not run" in ours; a controller the paper does not
        have gets its own rows with empty paper cells.
    required : optional rows (``joint``, ``rms_torque_nm``, ``peak_torque_nm``) of the
        torque any controller needs to track the reference
        (:meth:`~sts_repro.report.torque_floor.TorqueFloor.rows`), the last rows.
    """
    frame = prepare_metrics(metrics)
    header, rows = _table8_cells(frame, required)
    note = (
        "Ours beside the paper's Table 8; ratio = ours / paper (of the mean). Seeded rows "
        f"(proposed): {CI_NOTE}. The paper prints no torque for the Average rows.\n"
    )
    if required is not None:
        note += (
            f"{REQUIRED_LABEL}: the per-leg torque of the reference followed exactly on our "
            "plant (MuJoCo inverse dynamics), zero before seat-off (the seat carrying all it "
            "can) and the RMS over the whole run, so a floor for any controller that tracks "
            "the motion; its peak is from seat-off on.\n"
        )
    markdown = "**Table 8. Performance comparison of controllers.**\n\n" + markdown_table(
        header, rows, left=2
    )
    markdown += "\n" + note
    groups = " & ".join(
        f"\\multicolumn{{3}}{{c}}{{{_latex_cell(paper.METRIC_LABELS[m])}}}"
        for m in paper.TABLE8_METRICS
    )
    rules = " ".join(
        f"\\cmidrule(lr){{{3 + 3 * i}-{5 + 3 * i}}}" for i in range(len(paper.TABLE8_METRICS))
    )
    sub = " & ".join(["ours", "paper", "ratio"] * len(paper.TABLE8_METRICS))
    body = "\n".join(" & ".join(_latex_cell(c) for c in r) + " \\\\" for r in rows)
    latex = (
        "\\begin{table}[!ht]\n\\centering\n"
        "\\caption{Performance comparison of controllers: this reproduction beside the "
        "paper's Table 8 (ratio = ours / paper).}\n"
        "\\label{tab:repro_perf_comparison}\n\\scriptsize\n"
        f"\\begin{{tabular}}{{@{{}}ll{'rrr' * len(paper.TABLE8_METRICS)}@{{}}}}\n"
        "\\toprule\n"
        f"Controller & Joint & {groups} \\\\\n{rules}\n & & {sub} \\\\\n\\midrule\n"
        f"{body}\n\\bottomrule\n\\end{{tabular}}\n\\end{{table}}\n"
    )
    return markdown, latex


def write_table8(
    metrics: pd.DataFrame, out_dir: str | Path, required: pd.DataFrame | None = None
) -> list[Path]:
    """Write ``table8.md`` and ``table8.tex`` into ``out_dir``."""
    markdown, latex = table8(metrics, required)
    out_dir = Path(out_dir)
    return [write_text(out_dir / "table8.md", markdown), write_text(out_dir / "table8.tex", latex)]


# --------------------------------------------------------------------------- Table 9

TABLE9_COLUMNS: tuple[str, ...] = (
    "metric",
    "joint",
    "mfac",
    "mfac_diverged",
    "proposed_mean",
    "proposed_std",
    "proposed_ci95_half",
    "n_seeds",
    "n_diverged",
    "improvement_pct_mean",
    "improvement_pct_std",
    "improvement_pct_ci95_half",
    "paper_mfac",
    "paper_proposed",
    "paper_improvement_pct",
)


def td3_seed_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """The proposed controller's per-seed rows, or its single row as seed 0 when the
    evaluation wrote no per-seed rows for it."""
    seeds = seed_rows(frame, "proposed")
    if len(seeds):
        return seeds
    single = frame[frame["controller"] == "proposed"].copy()
    single["seed"] = 0
    return single


def _improvement_column(metric: str) -> str:
    return f"{metric}_improvement_pct"


def table9(metrics: pd.DataFrame, source: str = "metrics.csv") -> tuple[pd.DataFrame, str]:
    """Table 9: RBF-MFAC without TD3 (the ``mfac`` rows) and with it (``proposed``).

    For each seed ``s`` and metric ``m`` (RMSE, MAE, peak error) of joint ``j``:

    .. math:: I_s = 100\\,\\frac{m_{mfac} - m_{s}}{m_{mfac}}\\;\\%,

    reported as the mean and sample standard deviation (ddof = 1) over seeds, and the
    proposed metric likewise. Seeds whose run diverged stay in the statistics (their
    metrics cover the time they ran) and are counted in ``n_diverged``.

    Parameters
    ----------
    metrics : the rows of ``metrics.csv`` (as for :func:`table8`).
    source : the artifact's name in error messages.

    Returns
    -------
    (frame, markdown) : ``frame`` has the columns :data:`TABLE9_COLUMNS`, one row per
        metric and joint (the content of ``td3_improvement.csv``); ``markdown`` lays it
        out as the paper does, our rows beside the paper's.

    Raises
    ------
    ReportInputError
        When ``metrics`` has no ``mfac`` rows or no proposed rows.
    """
    frame = prepare_metrics(metrics, source)
    baseline = controller_rows(frame)
    baseline = baseline[baseline["controller"] == "mfac"].set_index("joint")
    if baseline.empty:
        raise ReportInputError(f"{source}: no 'mfac' rows (the RBF-MFAC baseline of Table 9)")
    seeds = td3_seed_rows(frame)
    if seeds.empty:
        raise ReportInputError(
            f"{source}: no 'proposed' rows, per seed or not (train a policy: make train)"
        )
    missing = [j for j in JOINTS if j not in baseline.index]
    if missing:
        raise ReportInputError(f"{source}: no 'mfac' row for joint {missing[0]!r}")
    seeds = seeds[seeds["joint"].isin(JOINTS)].copy()
    for metric in paper.TABLE9_METRICS:
        base = seeds["joint"].map(baseline[metric].astype(float))
        improvement = 100.0 * (base - seeds[metric].astype(float)) / base
        seeds[_improvement_column(metric)] = improvement.where(base != 0, np.nan)
    summarised = [*paper.TABLE9_METRICS, *map(_improvement_column, paper.TABLE9_METRICS)]
    stats = {
        joint: seed_statistics(seeds[seeds["joint"] == joint], summarised).set_index("metric")
        for joint in JOINTS
    }
    records = []
    for metric in paper.TABLE9_METRICS:
        for joint in JOINTS:
            proposed = stats[joint].loc[metric]
            improvement = stats[joint].loc[_improvement_column(metric)]
            records.append(
                {
                    "metric": metric,
                    "joint": joint,
                    "mfac": float(baseline.loc[joint, metric]),
                    "mfac_diverged": bool(baseline.loc[joint, "diverged"]),
                    "proposed_mean": proposed["mean"],
                    "proposed_std": proposed["std"],
                    "proposed_ci95_half": proposed["ci95_half"],
                    "n_seeds": int(proposed["n"]),
                    "n_diverged": int(seeds.loc[seeds["joint"] == joint, "diverged"].sum()),
                    "improvement_pct_mean": improvement["mean"],
                    "improvement_pct_std": improvement["std"],
                    "improvement_pct_ci95_half": improvement["ci95_half"],
                    "paper_mfac": paper.TABLE9["without_td3"][metric][joint],
                    "paper_proposed": paper.TABLE9["with_td3"][metric][joint],
                    "paper_improvement_pct": paper.TABLE9["improvement_pct"][metric][joint],
                }
            )
    table = pd.DataFrame(records, columns=list(TABLE9_COLUMNS))
    return table, _table9_markdown(table, seeds)


def _table9_markdown(table: pd.DataFrame, seeds: pd.DataFrame) -> str:
    header = ["Row"] + [
        f"{paper.METRIC_LABELS[m].split(' (')[0]} {j}" for m in paper.TABLE9_METRICS for j in JOINTS
    ]
    cells = {name: [] for name in ("mfac", "mfac_paper", "td3", "td3_paper", "imp", "imp_paper")}
    for metric in paper.TABLE9_METRICS:
        for joint in JOINTS:
            row = table[(table["metric"] == metric) & (table["joint"] == joint)].iloc[0]
            base = fmt(row["mfac"])
            if row["mfac_diverged"]:
                base += " (diverged)"
            td3 = fmt_mean_ci(row["proposed_mean"], row["proposed_ci95_half"], row["n_seeds"])
            imp = fmt_mean_ci(
                row["improvement_pct_mean"],
                row["improvement_pct_ci95_half"],
                row["n_seeds"],
                _DIGITS["pct"],
            )
            if row["n_diverged"]:
                td3 += f" ({row['n_diverged']}/{row['n_seeds']} diverged)"
            cells["mfac"].append(base)
            cells["mfac_paper"].append(fmt(row["paper_mfac"]))
            cells["td3"].append(td3)
            cells["td3_paper"].append(fmt(row["paper_proposed"]))
            cells["imp"].append(imp)
            cells["imp_paper"].append(fmt(row["paper_improvement_pct"], 2))
    n = int(seeds["seed"].nunique())
    seed_list = ", ".join(str(s) for s in sorted(seeds["seed"].unique()))
    rows = [
        ["RBF-MFAC (without TD3), ours", *cells["mfac"]],
        ["RBF-MFAC (without TD3), paper", *cells["mfac_paper"]],
        [f"RBF-MFAC + TD3 (proposed), ours, {n} seed(s)", *cells["td3"]],
        ["RBF-MFAC + TD3 (proposed), paper", *cells["td3_paper"]],
        ["Improvement (%), ours", *cells["imp"]],
        ["Improvement (%), paper", *cells["imp_paper"]],
    ]
    return (
        "**Table 9. Improvement in controller performance through TD3-assisted gain "
        "adaptation.**\n\n"
        + markdown_table(header, rows)
        + f"\nOurs: {CI_NOTE}, seeds {seed_list}; improvement = 100 (MFAC - "
        "proposed) / MFAC per seed, then its mean ± 95 % CI half-width. Positive = TD3 "
        "reduced the error.\n"
    )


def write_table9(metrics: pd.DataFrame, out_dir: str | Path) -> list[Path]:
    """Write ``td3_improvement.csv`` and ``td3_improvement.md`` into ``out_dir``."""
    table, markdown = table9(metrics)
    out_dir = Path(out_dir)
    return [
        write_csv(out_dir / "td3_improvement.csv", table),
        write_text(out_dir / "td3_improvement.md", markdown),
    ]


# -------------------------------------------------------------------------- Table 10


def _magnitude_key(value: float) -> float:
    return round(float(value), 6)


def robustness_cell(rows: pd.DataFrame) -> str:
    """One controller's RMSE (deg) cell: the value, ``mean ± 95 % CI half-width`` over seeds,
    "diverged" when every run diverged, with "(k/n diverged)" when some did (the
    statistics then cover the runs that finished)."""
    if rows.empty:
        return MISSING
    finished = rows[~rows["diverged"]]
    n, k = len(rows), int(rows["diverged"].sum())
    if finished.empty:
        return "diverged" if n == 1 else f"diverged ({k}/{n})"
    stats = seed_statistics(finished, ["rmse_deg"]).iloc[0]
    if finished["seed"].isna().all():  # a controller without seeds: its own value
        text = fmt(stats["mean"])
    else:
        text = fmt_mean_ci(stats["mean"], stats["ci95_half"], stats["n"])
    return text if k == 0 else f"{text} ({k}/{n} diverged)"


def table10(robustness: pd.DataFrame) -> str:
    """Table 10: RMSE of the disturbed joint against the disturbance magnitude.

    One sub-table per disturbed joint (hip, knee, ankle): rows are magnitudes (Nm),
    columns our controllers (the proposed one as mean ± 95 % CI over its seeds) and the
    paper's proposed column, whose NA cells read "NA (paper)". The RMSE is that of the
    joint the disturbance acts on, as in the paper.

    Parameters
    ----------
    robustness : the rows of ``robustness.csv``
        (:data:`~sts_repro.evaluation.metrics.ROBUSTNESS_COLUMNS`).
    """
    frame = prepare_robustness(robustness)
    frame = frame[frame["joint"] == frame["disturbed_joint"]]
    controllers = [
        c for c in table_controllers(frame["controller"]) if c in set(frame["controller"])
    ]
    magnitudes = sorted(
        {_magnitude_key(m) for m in frame["magnitude_nm"]} | set(paper.TABLE10), key=float
    )
    frame = frame.assign(key=frame["magnitude_nm"].map(_magnitude_key))
    parts = [
        "**Table 10. Tracking performance (RMSE, deg) of the disturbed joint under external "
        "joint torque disturbances.**\n"
    ]
    for disturbed in JOINTS:
        header = ["Disturbance (Nm)", *(f"{label(c)} ours" for c in controllers), "Proposed paper"]
        rows = []
        for magnitude in magnitudes:
            cells = [f"{magnitude:g}"]
            for controller in controllers:
                sel = frame[
                    (frame["controller"] == controller)
                    & (frame["disturbed_joint"] == disturbed)
                    & (frame["key"] == magnitude)
                ]
                cells.append(robustness_cell(sel))
            if magnitude in paper.TABLE10:
                published = paper.TABLE10[magnitude][disturbed]
                cells.append("NA (paper)" if published is None else fmt(published))
            else:
                cells.append(MISSING)
            rows.append(cells)
        parts.append(f"\n*Disturbance at the {disturbed}*\n\n" + markdown_table(header, rows))
    parts.append(
        "\nOurs: every controller (the paper reports the proposed one only); the proposed "
        f"cells are {CI_NOTE}. NA (paper): the paper did not test "
        "the ankle above 3 Nm.\n"
    )
    return "".join(parts)


def write_table10(robustness: pd.DataFrame, out_dir: str | Path) -> list[Path]:
    """Write ``table10.md`` into ``out_dir``."""
    return [write_text(Path(out_dir) / "table10.md", table10(robustness))]
