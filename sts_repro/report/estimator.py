r"""The RBF estimator at work: how active the network is, how well ``F-hat`` tracks the
lumped term, and how much of the torque it supplies, per RBF-MFAC run and joint.

Each joint's ultra-local model is ``qdd = F + a tau`` (in the controller's error unit);
the network's estimate enters the torque as ``-F-hat / a`` (Nm). From a run's
:class:`~sts_repro.evaluation.rollout.EstimateRecord`, over the ticks after seat-off
(the reference's Mid-Stand phase onwards, where the body moves and then holds the
standing posture) and both legs pooled:

.. math::

    \text{active share} = \frac{\#\{k : \|h(x_k)\|^2 > h_{min}\}}{N}, \qquad
    e_F = \sqrt{\frac{1}{N}\sum_k (\hat F_k - F_k)^2}, \qquad
    F_k = \ddot q_k - a\,\tau_k

    \text{torque share} = \frac{\sum_k \hat\tau_k\,\tau_k}{\sum_k \tau_k^2}, \qquad
    \hat\tau_k = -\hat F_k / a

with ``h_min`` = :data:`ACTIVE_H_SQ`. The torque share is the least-squares coefficient of
``tau-hat`` on the applied torque ``tau``: 1 when the estimate supplies the whole torque,
0 when it supplies none (or nothing in phase with it), negative when it works against
it. ``qdd`` is the plant's measured acceleration over the tick (the change of the joint
velocity over it), so ``F`` holds everything the model leaves out: gravity, inertia
coupling, the seat and the ground.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from sts_repro.artifacts import save_figure
from sts_repro.evaluation.rollout import Rollout
from sts_repro.joints import JOINTS
from sts_repro.reference.trajectory import PHASES

ACTIVE_H_SQ = 0.1
"""``||h||^2`` above which a tick counts as one where the network answers."""
SEAT_OFF_PHASE = PHASES.index("Mid-Stand")
"""The phase that starts at seat-off (:mod:`sts_repro.reference.phases`)."""
DISPLAY_SMOOTHING_TICKS = 20
"""The figure shows ``F`` as a moving mean over this many ticks (the measured
acceleration of one tick carries the contacts' impulses); the metrics use every tick."""
ESTIMATOR_COLUMNS: tuple[str, ...] = (
    "controller",
    "seed",
    "joint",
    "active_share",
    "mean_h_sq",
    "f_rms",
    "f_error_rms",
    "torque_share",
    "estimate_torque_rms_nm",
    "torque_rms_nm",
    "error_unit",
)
"""The columns of ``estimator.csv``: one row per RBF-MFAC run and joint, after seat-off;
``f_*`` in ``error_unit``/s^2."""


def after_seat_off(rollout: Rollout) -> np.ndarray:
    """(K,) mask of the ticks from seat-off on, without tick 0 (before any command)."""
    mask = np.asarray(rollout.phase) >= SEAT_OFF_PHASE
    mask[0] = False
    return mask


def estimator_metrics(rollout: Rollout) -> list[dict]:
    """Rows of :data:`ESTIMATOR_COLUMNS` for hip, knee and ankle (module docstring).

    A run that ends before seat-off has NaN metrics.

    Raises
    ------
    ValueError
        When the run has no estimator record.
    """
    estimate = rollout.estimate
    if estimate is None:
        raise ValueError(f"run {rollout.run_name!r} has no estimator record")
    mask = after_seat_off(rollout)
    rows = []
    for j, joint in enumerate(JOINTS):
        h_sq = estimate.h_sq[mask, :, j].ravel()
        f_hat = estimate.f_hat[mask, :, j].ravel()
        f_true = estimate.f_true[mask, :, j].ravel()
        tau = rollout.torque[mask, :, j].ravel()
        tau_hat = -f_hat / estimate.a[j]
        tau_sq = float(np.sum(tau**2))
        if not mask.any():
            h_sq = f_hat = f_true = tau = tau_hat = np.full(1, np.nan)
        rows.append(
            {
                "controller": rollout.controller,
                "seed": rollout.seed,
                "joint": joint,
                "active_share": float(np.mean(h_sq > ACTIVE_H_SQ)) if mask.any() else np.nan,
                "mean_h_sq": float(np.mean(h_sq)),
                "f_rms": float(np.sqrt(np.mean(f_true**2))),
                "f_error_rms": float(np.sqrt(np.mean((f_hat - f_true) ** 2))),
                "torque_share": float(np.sum(tau_hat * tau) / tau_sq) if tau_sq > 0 else np.nan,
                "estimate_torque_rms_nm": float(np.sqrt(np.mean(tau_hat**2))),
                "torque_rms_nm": float(np.sqrt(np.mean(tau**2))),
                "error_unit": estimate.error_unit,
            }
        )
    return rows


def estimator_table(rollouts: Sequence[Rollout]) -> pd.DataFrame:
    """:func:`estimator_metrics` of every run with an estimator record."""
    rows = [row for r in rollouts if r.estimate is not None for row in estimator_metrics(r)]
    return pd.DataFrame(rows, columns=list(ESTIMATOR_COLUMNS)).astype({"seed": "Int64"})


def estimator_lines(table: pd.DataFrame) -> list[str]:
    """One sentence per controller of :func:`estimator_table` (a seeded controller's
    values are means over its seeds)."""
    lines = []
    for controller, group in table.groupby("controller", sort=False):
        means = group.groupby("joint", sort=False)[
            ["torque_share", "active_share", "f_error_rms", "f_rms"]
        ].mean()
        seeds = group["seed"].dropna().nunique()
        over = f" (mean over {seeds} seeds)" if seeds > 1 else ""
        hip = means.loc["hip"]
        if means["torque_share"].isna().all():
            # A run shorter than the rise (e.g. make smoke's 1 s) has no tick after seat-off.
            lines.append(f"{controller}{over}: no tick after seat-off, nothing to measure.")
            continue
        others = ", ".join(f"{j} {100 * means.loc[j, 'torque_share']:.0f} %" for j in JOINTS[1:])
        unit = str(group["error_unit"].iloc[0])
        lines.append(
            f"{controller}{over}: the estimate supplies {100 * hip['torque_share']:.0f} % of the "
            f"hip torque after seat-off ({others}); ||h||^2 > {ACTIVE_H_SQ:g} on "
            f"{100 * hip['active_share']:.0f} % of the hip's ticks after seat-off; F-hat's "
            f"error RMS {hip['f_error_rms']:.0f} against an F of RMS {hip['f_rms']:.0f} "
            f"{unit}/s^2 (hip)."
        )
    return lines


def _moving_mean(values: np.ndarray, n: int) -> np.ndarray:
    if len(values) < n:
        return values
    kernel = np.ones(n) / n
    return np.convolve(values, kernel, mode="same")


def estimator_figure(rollouts: Sequence[Rollout], path_stem: str | Path) -> list[Path]:
    """``fig_estimator.png/pdf``: per joint (rows), the activation ``||h||^2`` (log scale)
    and ``F-hat`` beside the lumped ``F`` (smoothed over
    :data:`DISPLAY_SMOOTHING_TICKS`), right leg, one colour per run (a seeded controller
    by its first seed), seat-off dash-dotted; ``||h||^2`` is drawn down to 1e-60 (below
    it, as 1e-60); returns the paths written."""
    runs: dict[str, Rollout] = {}
    for r in rollouts:
        if r.estimate is not None:
            runs.setdefault(r.controller, r)
    fig = Figure(figsize=(11.0, 8.5), layout="constrained")
    axes = fig.subplots(len(JOINTS), 2, sharex=True, squeeze=False)
    colors = [f"C{i}" for i in range(10)]
    for i, r in enumerate(runs.values()):
        color = colors[i % len(colors)]
        est = r.estimate
        label = r.run_name
        for j in range(len(JOINTS)):
            h_sq = np.where(np.isfinite(est.h_sq[:, 0, j]), est.h_sq[:, 0, j], np.nan)
            axes[j, 0].semilogy(r.t, np.maximum(h_sq, 1e-60), color=color, lw=1.0, label=label)
            f_true = np.nan_to_num(est.f_true[:, 0, j])
            axes[j, 1].plot(
                r.t,
                _moving_mean(f_true, DISPLAY_SMOOTHING_TICKS),
                color=color,
                lw=0.8,
                ls="--",
            )
            axes[j, 1].plot(r.t, est.f_hat[:, 0, j], color=color, lw=1.3, label=label)
    unit = next((r.estimate.error_unit for r in runs.values()), "deg")
    first = next(iter(runs.values()), None)
    seat_off = None if first is None else np.flatnonzero(after_seat_off(first))
    for j, joint in enumerate(JOINTS):
        if seat_off is not None and seat_off.size:
            for ax in axes[j]:
                ax.axvline(first.t[seat_off[0]], color="0.3", lw=0.8, ls="-.")
        axes[j, 0].axhline(ACTIVE_H_SQ, color="0.5", lw=0.8, ls=":")
        axes[j, 0].set_ylabel(f"{joint}: ||h||^2")
        axes[j, 1].set_ylabel(f"{joint}: F ({unit}/s^2)")
    axes[0, 0].set_title("activation ||h(x)||^2 (dotted: the active threshold; dash-dot: seat-off)")
    axes[0, 1].set_title("F-hat (solid) and the lumped F = qdd - a tau (dashed)")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    if runs:
        axes[0, 1].legend(fontsize=7, loc="best")
    return save_figure(fig, path_stem)
