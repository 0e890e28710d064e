"""The paper's Figs. 9-14 and the disturbance-sweep figure, from our artifacts.

- Figs. 9-11 (:func:`tracking_figure`): per joint, (a) the angle of every controller
  with the reference, (b) the tracking error ``q - q_ref``; the five sit-to-stand
  phases shaded.
- Fig. 12 (:func:`torque_figure`): the applied torque per joint.
- Fig. 13 (:func:`rmse_radar_figure`): RMSE per joint on a radar chart.
- Fig. 14 (:func:`training_figure`): TD3 training convergence per joint, episode
  reward and its smoothed average, every seed.
- Sweep (:func:`sweep_figure`): RMSE of the disturbed joint against the disturbance
  magnitude, one panel per disturbed joint, a line per controller, the paper's
  proposed values as labelled markers.

Time series are the right leg's (the motion and the controllers are symmetric; the
left leg's curves lie on top of them). Figures are built on :class:`matplotlib.figure.
Figure` directly, without pyplot, so no global backend state is touched; each
``<name>_plot`` returns the Figure (what the tests read back) and ``<name>_figure`` saves
it as PNG and PDF through atomic writes.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter
from matplotlib.transforms import blended_transform_factory

from sts_repro.artifacts import save_figure
from sts_repro.evaluation.metrics import (
    METRICS_CSV_COLUMNS,
    rollout_metrics,
    seed_mean_rows,
    seed_statistics,
)
from sts_repro.evaluation.rollout import Rollout, RolloutFileError
from sts_repro.joints import JOINTS
from sts_repro.reference.trajectory import PHASES
from sts_repro.report import paper
from sts_repro.report.tables import (
    ReportInputError,
    check_columns,
    controller_rows,
    label,
    prepare_metrics,
    prepare_robustness,
    table_controllers,
)
from sts_repro.rl.seed_group import CURVE_COLUMNS

RIGHT = 0  # side index plotted (SIDES = right, left)
_PLAIN = FuncFormatter(lambda value, _: f"{value:g}")
# Log-axis minor ticks: label 2x and 5x of each decade only, to keep the axis readable.
_PLAIN_2_5 = FuncFormatter(lambda value, _: f"{value:g}" if f"{value:.0e}"[0] in "25" else "")
_COLORS = {"pid": "C0", "lqr": "C1", "smc": "C2", "mfac": "C3", "proposed": "black"}
_SEED_STYLES = ("-", "--", ":", "-.")
_PHASE_SHADES = ("#f2f2f2", "#dfe9f5", "#f7ecdc", "#e3f1e1", "#efe2f0")


def load_runs(evaluation_dir: str | Path) -> list[Rollout]:
    """Every run record (``*.npz``) in ``evaluation_dir``, in file name order."""
    try:
        return [Rollout.from_npz(path) for path in sorted(Path(evaluation_dir).glob("*.npz"))]
    except RolloutFileError as error:
        raise ReportInputError(str(error)) from None


def group_runs(runs: Iterable[Rollout]) -> dict[str, list[Rollout]]:
    """Runs grouped by controller (seeds of one controller together), paper order first."""
    groups: dict[str, list[Rollout]] = {}
    for run in runs:
        groups.setdefault(run.controller, []).append(run)
    order = [c for c in table_controllers(groups) if c in groups]
    return {c: groups[c] for c in order}


def metrics_from_runs(runs: Iterable[Rollout]) -> pd.DataFrame:
    """The rows ``metrics.csv`` would hold for ``runs``: Table 4's metrics per run and,
    for a seeded controller, its mean over seeds."""
    rows = []
    for members in group_runs(runs).values():
        per_run = [row for run in members for row in rollout_metrics(run)]
        rows.extend(per_run)
        if members[0].seed is not None:
            rows.extend(seed_mean_rows(per_run))
    frame = pd.DataFrame(rows, columns=list(METRICS_CSV_COLUMNS))
    return frame.astype({"seed": "Int64"})


def color(controller: str, index: int = 0) -> str:
    return _COLORS.get(controller, f"C{4 + index % 6}")


# --------------------------------------------------------------------------- helpers


def _phase_segments(phase: np.ndarray | None, t: np.ndarray) -> list[tuple[int, float, float]]:
    """``(phase index, start s, end s)`` of each contiguous phase."""
    if phase is None or len(phase) == 0:
        return []
    phase = np.asarray(phase).astype(int)
    cuts = np.flatnonzero(np.diff(phase)) + 1
    starts = np.r_[0, cuts]
    ends = np.r_[cuts, len(phase) - 1]
    return [(int(phase[s]), float(t[s]), float(t[e])) for s, e in zip(starts, ends, strict=True)]


def _shade_phases(axes: Sequence, segments, labels_on=None) -> None:
    for index, start, end in segments:
        for ax in axes:
            ax.axvspan(start, end, color=_PHASE_SHADES[index % len(_PHASE_SHADES)], zorder=0)
        if labels_on is not None:
            name = PHASES[index] if 0 <= index < len(PHASES) else str(index)
            transform = blended_transform_factory(labels_on.transData, labels_on.transAxes)
            labels_on.text(
                (start + end) / 2,
                1.01,
                name,
                transform=transform,
                ha="center",
                va="bottom",
                fontsize=7,
            )


def _run_label(controller: str, members: list[Rollout]) -> str:
    text = label(controller)
    if len(members) > 1:
        text += f" ({len(members)} seeds)"
    diverged = [r for r in members if r.diverged]
    if diverged:
        first = min(diverged, key=lambda r: r.diverged_time_s or math.inf)
        when = first.diverged_time_s
        text += (", diverged" if when is None else f", diverged at t = {when:.2f} s") + (
            f" ({len(diverged)}/{len(members)})" if len(members) > 1 else ""
        )
    return text


def _longest(groups: Mapping[str, list[Rollout]]) -> Rollout:
    return max((r for members in groups.values() for r in members), key=lambda r: len(r.t))


def _plot_groups(ax, groups, values) -> None:
    """One line per run, a legend entry per controller; ``values(run)`` gives y.
    Seeds of one controller share its colour and differ in line style."""
    for i, (controller, members) in enumerate(groups.items()):
        width = 1.6 if controller == "proposed" else 1.0
        for k, run in enumerate(members):
            y = values(run)
            ax.plot(
                run.t,
                y,
                color=color(controller, i),
                lw=width,
                ls=_SEED_STYLES[k % len(_SEED_STYLES)],
                label=_run_label(controller, members) if k == 0 else None,
            )
            if run.diverged:
                ax.plot(run.t[-1], y[-1], "x", color=color(controller, i), ms=7, mew=2)


def _require_runs(runs: Iterable[Rollout]) -> dict[str, list[Rollout]]:
    groups = group_runs(runs)
    if not groups:
        raise ReportInputError("no evaluation runs to plot (no <run>.npz records)")
    return groups


# --------------------------------------------------------------------------- figures


def tracking_plot(runs: Iterable[Rollout], joint: str) -> Figure:
    """Figs. 9-11: (a) joint angle of every controller and the reference, (b) tracking
    error ``e = q - q_ref``, both in degrees, phases shaded."""
    if joint not in JOINTS:
        raise ValueError(f"unknown joint {joint!r}; expected one of {', '.join(JOINTS)}")
    j = JOINTS.index(joint)
    groups = _require_runs(runs)
    longest = _longest(groups)
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    ax_q, ax_e = fig.subplots(2, 1, sharex=True)
    _shade_phases((ax_q, ax_e), _phase_segments(longest.phase, longest.t), labels_on=ax_q)
    reference_deg = np.rad2deg(longest.q_ref[:, j])
    ax_q.plot(longest.t, reference_deg, color="0.6", lw=3.0, label="Reference", zorder=1)
    _plot_groups(ax_q, groups, lambda r: np.rad2deg(r.q[:, RIGHT, j]))
    _plot_groups(ax_e, groups, lambda r: np.rad2deg(r.error[:, RIGHT, j]))
    ax_e.axhline(0.0, color="0.5", lw=0.6)
    ax_q.set_ylabel(f"{joint} angle (deg)")
    ax_e.set_ylabel("tracking error (deg)")
    ax_e.set_xlabel("time (s)")
    ax_q.set_title(f"(a) {joint} joint angle tracking (right leg)", loc="left", pad=14)
    ax_e.set_title("(b) tracking error q - q_ref", loc="left")
    ax_q.legend(fontsize=7, loc="best")
    return fig


def tracking_figure(runs: Iterable[Rollout], joint: str, path_stem: str | Path) -> list[Path]:
    """:func:`tracking_plot` saved as ``path_stem``.png and .pdf."""
    return _save(tracking_plot(runs, joint), path_stem)


def torque_plot(runs: Iterable[Rollout]) -> Figure:
    """Fig. 12: the applied torque of every controller at (a) hip, (b) knee, (c) ankle."""
    groups = _require_runs(runs)
    longest = _longest(groups)
    fig = Figure(figsize=(8.0, 8.0), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    _shade_phases(axes, _phase_segments(longest.phase, longest.t), labels_on=axes[0])
    for j, (ax, joint) in enumerate(zip(axes, JOINTS, strict=True)):
        _plot_groups(ax, groups, lambda r, j=j: r.torque[:, RIGHT, j])
        ax.set_ylabel(f"{joint} torque (Nm)")
        ax.set_title(f"({'abc'[j]}) {joint} (right leg)", loc="left", pad=14 if j == 0 else 4)
    axes[-1].set_xlabel("time (s)")
    axes[0].legend(fontsize=7, loc="best")
    return fig


def torque_figure(runs: Iterable[Rollout], path_stem: str | Path) -> list[Path]:
    """:func:`torque_plot` saved as ``path_stem``.png and .pdf."""
    return _save(torque_plot(runs), path_stem)


def rmse_radar_plot(metrics: pd.DataFrame) -> Figure:
    """Fig. 13: RMSE (deg) at hip, knee and ankle of every controller on a radar chart.

    Diverged controllers are left off (their RMSE covers a truncated run and would
    flatten the others) and named under the chart.
    """
    frame = controller_rows(prepare_metrics(metrics))
    controllers = [
        c for c in table_controllers(frame["controller"]) if c in set(frame["controller"])
    ]
    angles = np.linspace(0.0, 2 * np.pi, len(JOINTS), endpoint=False)
    fig = Figure(figsize=(5.5, 5.5), layout="constrained")
    ax = fig.add_subplot(projection="polar")
    left_off = []
    for i, controller in enumerate(controllers):
        rows = frame[frame["controller"] == controller].set_index("joint")
        if any(j not in rows.index for j in JOINTS):
            continue
        if rows.loc[list(JOINTS), "diverged"].any():
            left_off.append(label(controller))
            continue
        values = rows.loc[list(JOINTS), "rmse_deg"].to_numpy(dtype=float)
        closed = np.r_[angles, angles[:1]]
        ax.plot(
            closed,
            np.r_[values, values[:1]],
            "-o",
            color=color(controller, i),
            label=label(controller),
            lw=1.6 if controller == "proposed" else 1.0,
        )
        ax.fill(closed, np.r_[values, values[:1]], color=color(controller, i), alpha=0.06)
    ax.set_xticks(angles, [j.capitalize() for j in JOINTS])
    ax.set_title("RMSE (deg) per joint", pad=16)
    ax.legend(fontsize=7, loc="upper right", bbox_to_anchor=(1.25, 1.1))
    if left_off:
        fig.text(0.02, 0.01, "diverged, not drawn: " + ", ".join(left_off), fontsize=7)
    return fig


def rmse_radar_figure(metrics: pd.DataFrame, path_stem: str | Path) -> list[Path]:
    """:func:`rmse_radar_plot` saved as ``path_stem``.png and .pdf."""
    return _save(rmse_radar_plot(metrics), path_stem)


def read_training_curves(training_dir: str | Path) -> pd.DataFrame:
    """``seed_<k>/training_curve.csv`` of every seed under ``training_dir``, with a
    ``seed`` column; an empty frame when there is none."""
    frames = []
    for path in sorted(Path(training_dir).glob("seed_*/training_curve.csv")):
        match = re.fullmatch(r"seed_(\d+)", path.parent.name)
        if match is None:
            continue
        frame = pd.read_csv(path)
        check_columns(frame, CURVE_COLUMNS, str(path))
        frames.append(frame.assign(seed=int(match[1])))
    if not frames:
        return pd.DataFrame(columns=[*CURVE_COLUMNS, "seed"])
    return pd.concat(frames, ignore_index=True).sort_values(["seed", "joint", "episode"])


def training_plot(curves: pd.DataFrame | Mapping[int, pd.DataFrame]) -> Figure:
    """Fig. 14: per joint, every seed's episode reward (thin) and the smoothed average
    reward of the training log (thick), one colour per seed.

    Parameters
    ----------
    curves : ``training_curve.csv`` rows (``episode, joint, reward, average_reward``),
        with a ``seed`` column for several seeds, or ``{seed: frame}``.
    """
    if isinstance(curves, Mapping):
        curves = pd.concat([f.assign(seed=s) for s, f in curves.items()], ignore_index=True)
    check_columns(curves, CURVE_COLUMNS, "training curve")
    if curves.empty:
        raise ReportInputError("training curve: no rows")
    if "seed" not in curves.columns:
        curves = curves.assign(seed=0)
    fig = Figure(figsize=(8.0, 8.0), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    for j, (ax, joint) in enumerate(zip(axes, JOINTS, strict=True)):
        for i, (seed, frame) in enumerate(curves[curves["joint"] == joint].groupby("seed")):
            frame = frame.sort_values("episode")
            ax.plot(frame["episode"], frame["reward"], color=f"C{i}", lw=0.8, alpha=0.4)
            ax.plot(
                frame["episode"],
                frame["average_reward"],
                color=f"C{i}",
                lw=1.8,
                label=f"seed {seed}: average reward",
            )
        ax.set_ylabel(f"{joint} reward")
        ax.set_title(f"({'abc'[j]}) {joint} agent (thin: episode reward)", loc="left")
        ax.legend(fontsize=7, loc="lower right")
    axes[-1].set_xlabel("episode")
    return fig


def training_figure(
    curves: pd.DataFrame | Mapping[int, pd.DataFrame], path_stem: str | Path
) -> list[Path]:
    """:func:`training_plot` saved as ``path_stem``.png and .pdf."""
    return _save(training_plot(curves), path_stem)


def sweep_plot(robustness: pd.DataFrame) -> Figure:
    """RMSE (deg, log scale) of the disturbed joint against the disturbance magnitude:
    one panel per disturbed joint, a line per controller (the proposed one as mean ±
    sample std over its seeds), the paper's proposed values as open squares.
    A magnitude at which a controller diverged is an ``x`` at the top of the panel."""
    frame = prepare_robustness(robustness)
    frame = frame[frame["joint"] == frame["disturbed_joint"]]
    controllers = [
        c for c in table_controllers(frame["controller"]) if c in set(frame["controller"])
    ]
    fig = Figure(figsize=(11.0, 3.8), layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, disturbed in zip(axes, JOINTS, strict=True):
        top = blended_transform_factory(ax.transData, ax.transAxes)
        for i, controller in enumerate(controllers):
            sel = frame[
                (frame["controller"] == controller) & (frame["disturbed_joint"] == disturbed)
            ]
            if sel.empty:
                continue
            stats = seed_statistics(
                sel[~sel["diverged"]], ["rmse_deg"], by=("magnitude_nm",)
            ).sort_values("magnitude_nm")
            c = color(controller, i)
            ax.errorbar(
                stats["magnitude_nm"],
                stats["mean"],
                yerr=stats["std"].where(stats["n"] > 1).fillna(0.0),
                color=c,
                marker="o",
                ms=4,
                lw=1.6 if controller == "proposed" else 1.0,
                capsize=3,
                label=label(controller),
            )
            diverged = sorted(set(sel.loc[sel["diverged"], "magnitude_nm"]))
            if diverged:
                ax.plot(diverged, [0.97] * len(diverged), "x", color=c, ms=8, mew=2, transform=top)
        published = [
            (m, v[disturbed]) for m, v in paper.TABLE10.items() if v[disturbed] is not None
        ]
        if published:
            m, v = zip(*published, strict=True)
            ax.plot(m, v, "s--", mfc="none", color="0.3", lw=0.8, label="Proposed, paper")
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(_PLAIN)
        ax.yaxis.set_minor_formatter(_PLAIN_2_5)
        ax.set_xticks(sorted(set(frame["magnitude_nm"]) | set(paper.TABLE10)))
        ax.set_title(f"disturbance at the {disturbed}", loc="left")
        ax.set_xlabel("disturbance magnitude (Nm)")
        ax.set_ylabel(f"{disturbed} RMSE (deg)")
    if frame["diverged"].any():
        axes[0].plot([], [], "x", color="0.3", ms=8, mew=2, label="diverged (at the top)")
    axes[0].legend(fontsize=7, loc="best")
    return fig


def sweep_figure(robustness: pd.DataFrame, path_stem: str | Path) -> list[Path]:
    """:func:`sweep_plot` saved as ``path_stem``.png and .pdf."""
    return _save(sweep_plot(robustness), path_stem)


GAIN_NAMES: tuple[str, ...] = ("k1", "k2", "K_r")
"""The scheduled gains, in the order of the last axis of ``Rollout.gain_scale``."""


def schedule_plot(runs: Iterable[Rollout]) -> Figure:
    """The gain scales the TD3 scheduler chose over the rise, per joint: the mean over
    the seeds (a line per gain) and their range (shaded), the phases behind.

    A constant schedule is a flat line; the mapping keeps every scale in [0.5, 1.5]
    (Sec. 3.4), so the plot shows where and how far the learned schedule departs from
    the nominal gains (1) and from the all-maximum constant (1.5).
    """
    scheduled = [r for r in runs if r.gain_scale is not None]
    if not scheduled:
        raise ReportInputError("no run with a gain schedule to plot (no gain_scale)")
    n = min(len(r.t) for r in scheduled)
    t = scheduled[0].t[:n]
    scales = np.stack([r.gain_scale[:n] for r in scheduled])  # (seeds, K, joint, gain)
    fig = Figure(figsize=(8.0, 7.0), layout="constrained")
    axes = fig.subplots(len(JOINTS), 1, sharex=True)
    _shade_phases(axes, _phase_segments(scheduled[0].phase[:n], t), labels_on=axes[0])
    for j, (ax, joint) in enumerate(zip(axes, JOINTS, strict=True)):
        for g, gain in enumerate(GAIN_NAMES):
            values = scales[:, :, j, g]
            line = f"C{g}"
            ax.plot(t, values.mean(axis=0), color=line, lw=1.4, label=f"{gain} (mean)")
            ax.fill_between(t, values.min(axis=0), values.max(axis=0), color=line, alpha=0.2)
        ax.axhline(1.0, color="0.4", lw=0.6, ls="--")
        ax.set_ylim(0.45, 1.55)
        ax.set_ylabel(f"{joint} gain scale")
        ax.set_title(f"({'abc'[j]}) {joint}", loc="left", pad=14 if j == 0 else 4)
    axes[-1].set_xlabel("time (s)")
    axes[0].legend(
        fontsize=7, loc="lower right", title=f"{len(scheduled)} seeds: mean, range shaded"
    )
    return fig


def schedule_figure(runs: Iterable[Rollout], path_stem: str | Path) -> list[Path]:
    """:func:`schedule_plot` saved as ``path_stem``.png and .pdf."""
    return _save(schedule_plot(runs), path_stem)


def evaluation_figures(
    runs: Iterable[Rollout], out_dir: str | Path, metrics: pd.DataFrame | None = None
) -> dict[str, list[Path]]:
    """Figs. 9-13 into ``out_dir`` (``fig09_hip_tracking.png`` ... ``fig13_rmse_radar``),
    and ``fig_schedule`` (:func:`schedule_plot`) when a run has a gain schedule.

    Parameters
    ----------
    runs : the evaluation's run records (the seeds of one controller are drawn
        together).
    metrics : the ``metrics.csv`` rows for the radar chart; computed from ``runs``
        with Table 4's definitions when not given.
    """
    runs = list(runs)
    out_dir = Path(out_dir)
    figures = {}
    for number, joint in zip((9, 10, 11), JOINTS, strict=True):
        name = f"fig{number:02d}_{joint}_tracking"
        figures[name] = tracking_figure(runs, joint, out_dir / name)
    figures["fig12_torques"] = torque_figure(runs, out_dir / "fig12_torques")
    figures["fig13_rmse_radar"] = rmse_radar_figure(
        metrics_from_runs(runs) if metrics is None else metrics, out_dir / "fig13_rmse_radar"
    )
    if any(r.gain_scale is not None for r in runs):
        figures["fig_schedule"] = schedule_figure(runs, out_dir / "fig_schedule")
    return figures


def _save(fig: Figure, path_stem: str | Path) -> list[Path]:
    return save_figure(fig, path_stem)
