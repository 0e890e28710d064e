"""The reference stage: build the 1 kHz sit-to-stand reference and check it on the plant.

``run(cfg)`` reads the ``reference`` config node (source ``synthetic`` or ``opensim``),
applies the paper's processing (:mod:`sts_repro.reference.processing`), labels the
phases (:mod:`sts_repro.reference.phases`) and writes, under ``paths.reference_dir``:

- ``reference.npz``: ``t``, ``q``, ``qd``, ``qdd``, ``phase``, the trunk's ``trunk_q``,
  ``trunk_qd``, ``trunk_qdd``, the arms' ``arm_q``, ``arm_qd``, ``arm_qdd``,
  ``format_version``, ``source``, ``meta`` (see
  :mod:`sts_repro.reference.io`);
- ``reference.csv``: the same columns, radians (names carry the units);
- ``reference_fig3.png`` / ``.pdf``: angles and velocities over the cycle with the phases
  (the paper's Fig. 3), the human's trunk, shoulder and elbow beside the three
  exoskeleton joints.

All files are rendered in memory first and each is written atomically, so a failing
run leaves no partial artifact. The stage also checks each reference on the plant it
will start (seated at the reference's first sample): its balance and whether the seat
lets the hips go (:mod:`sts_repro.reference.plant_check`). An OpenSim recording's
rises are each built, checked and listed first (``rises.csv``,
:mod:`sts_repro.reference.recorded`); ``reference.opensim.rise`` chooses which are
written.
"""

from __future__ import annotations

import io
import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sts_repro.artifacts import atomic_write, write_csv, write_json
from sts_repro.joints import JOINTS
from sts_repro.logging.blueprints import reference_blueprint
from sts_repro.logging.recording import recording
from sts_repro.logging.reference import log_reference
from sts_repro.reference.io import save_reference
from sts_repro.reference.plant_check import StaticCheck, static_check
from sts_repro.reference.recorded import (
    RISE_LIST_COLUMNS,
    chosen_references,
    recording_references,
    rise_list_lines,
    rises_manifest_path,
)
from sts_repro.reference.trajectory import HUMAN_JOINTS, PHASES, REFERENCE_JOINTS, Reference
from sts_repro.runs.subject import build_reference
from sts_repro.task import SitToStandPhysics

logger = logging.getLogger(__name__)


def reference_csv(ref: Reference) -> bytes:
    """CSV text of the reference: time, angles, velocities, accelerations (rad) of the
    three joints and the trunk, phase."""
    columns = {"t_s": ref.t}
    for key, unit in (("q", "rad"), ("qd", "rad_s"), ("qdd", "rad_s2")):
        arr = getattr(ref, key)
        for j, joint in enumerate(JOINTS):
            columns[f"{joint}_{key}_{unit}"] = arr[:, j]
        human = getattr(ref, f"human_{key}")
        for j, joint in enumerate(HUMAN_JOINTS):
            columns[f"{joint}_{key}_{unit}"] = human[:, j]
    names = list(columns)
    body = np.column_stack([columns[n] for n in names])
    out = io.StringIO()
    out.write(",".join(names + ["phase", "phase_name"]) + "\n")
    for row, p in zip(body, ref.phase, strict=True):
        out.write(",".join(f"{v:.9g}" for v in row) + f",{int(p)},{PHASES[p]}\n")
    return out.getvalue().encode()


def reference_plot(ref: Reference, seat_off_index: int, title: str) -> Figure:
    """The paper's Fig. 3: (a) joint angles, (b) angular velocities, phases shaded, on
    matplotlib's Agg canvas (no pyplot state)."""
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 1, sharex=True)
    colors = ("#cfd8dc", "#ffe0b2", "#c8e6c9", "#bbdefb", "#e1bee7")
    series = (
        (np.rad2deg(np.column_stack([ref.q, ref.human_q])), "angle (deg)"),
        (np.rad2deg(np.column_stack([ref.qd, ref.human_qd])), "velocity (deg/s)"),
    )
    for ax, (values, label), tag in zip(axes, series, ("(a)", "(b)"), strict=True):
        for p, name in enumerate(PHASES):
            inside = np.nonzero(ref.phase == p)[0]
            if inside.size:
                ax.axvspan(ref.t[inside[0]], ref.t[inside[-1]], color=colors[p], lw=0)
                if ax is axes[0]:
                    mid = 0.5 * (ref.t[inside[0]] + ref.t[inside[-1]])
                    ax.text(
                        mid,
                        1.01,
                        name,
                        transform=ax.get_xaxis_transform(),
                        ha="center",
                        va="bottom",
                        fontsize=8,
                    )
        for j, joint in enumerate(JOINTS):
            ax.plot(ref.t, values[:, j], label=joint)
        # The trunk and the arms are the human's (their own servos track them), not
        # exoskeleton joints.
        for j, (joint, style) in enumerate(
            (("trunk (lumbar)", ":"), ("shoulder", "-."), ("elbow", (0, (1, 3)))), start=3
        ):
            ax.plot(ref.t, values[:, j], color="0.35", ls=style, label=f"{joint}, human")
        ax.axvline(ref.t[seat_off_index], color="k", ls="--", lw=0.8, label="seat-off")
        ax.set_ylabel(label)
        ax.text(0.01, 0.95, tag, transform=ax.transAxes, va="top")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=10)
    return fig


def reference_figure(ref: Reference, seat_off_index: int, title: str) -> dict[str, bytes]:
    """:func:`reference_plot` rendered off-screen to PNG and PDF bytes."""
    fig = reference_plot(ref, seat_off_index, title)
    out = {}
    for fmt in ("png", "pdf"):
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=150)
        out[fmt] = buf.getvalue()
    return out


def summary_lines(ref: Reference, meta: Mapping[str, Any], check: StaticCheck) -> list[str]:
    """What the stage logs: the reference's landmarks and its static check."""
    deg = np.rad2deg(np.column_stack([ref.q, ref.human_q]))
    so = int(meta["seat_off_index"])
    cop = check.cop

    def angles(row: np.ndarray) -> str:
        return ", ".join(f"{j} {v:.1f}" for j, v in zip(REFERENCE_JOINTS, row, strict=True))

    lines = [
        f"reference: source={meta['source']}, {len(ref)} samples, {ref.duration_s:g} s "
        f"at {1.0 / ref.dt_s:g} Hz",
        f"  start (deg):    {angles(deg[0])}",
        f"  seat-off (deg): {angles(deg[so])} at {ref.t[so]:.2f} s",
        f"  peak (deg):     {angles(deg.max(axis=0))}",
        f"  end (deg):      {angles(deg[-1])}",
        "  phases start (s): "
        + ", ".join(f"{k} {v:.2f}" for k, v in meta["phase_start_s"].items() if k in PHASES),
        "  the seat carries nothing from "
        + (
            f"{check.feet_only_from_s:.2f} s (the plant's hips leave the seat at "
            f"{check.hips_leave_seat_s:.2f} s)"
            if check.hips_leave_seat_s is not None
            else f"{check.feet_only_from_s:.2f} s (the hips never leave the seat)"
        ),
        f"  from then on: COM outside the feet by at most {check.com_outside_feet_m:.4f} m "
        f"(support x {check.support_x_m[0]:.3f}..{check.support_x_m[1]:.3f} m, COM x "
        f"{check.com_x_range_m[0]:.3f}..{check.com_x_range_m[1]:.3f} m); "
        f"max |COM - ankle| {check.com_from_ankle_m:.4f} m",
        f"  from then on, by inverse dynamics: COP of the feet x {np.nanmin(cop.x):.3f}.."
        f"{np.nanmax(cop.x):.3f} m, outside the soles for {cop.seconds_outside:.2f} s"
        + (f" (at most {cop.max_distance_outside_m:.4f} m)" if cop.seconds_outside > 0 else ""),
        "  static torque per side from then on, max |tau| (Nm): "
        + ", ".join(
            f"{j} {v:.1f} at {t:.2f} s (limit {lim:.0f})"
            for j, v, t, lim in zip(
                JOINTS,
                check.static_torque_nm,
                check.static_torque_time_s,
                check.torque_limit_nm,
                strict=True,
            )
        )
        + f"; the human's trunk {check.trunk_torque_nm:.1f}",
    ]
    return lines


def run(cfg: Mapping) -> dict[str, Any]:
    """Build, check and write the reference(s); return paths, meta and the check numbers.

    An OpenSim recording's rises are listed first (logged; ``rises.csv``). With
    ``reference.opensim.rise=all`` every usable rise is written to
    ``<reference_dir>/rises/rise_<k>/`` with the manifest ``rises/rises.json``, and a
    ``reference.npz`` of an earlier run is removed, so that the evaluation finds the
    rises; otherwise the one reference goes to ``<reference_dir>/reference.npz``.

    Raises
    ------
    ReferenceDataError
        For bad input (OpenSim file, settings, a reference no one or the plant's seat
        can take); nothing is written then.
    """
    out_dir = Path(str(cfg["paths"]["reference_dir"]))
    if str(cfg["reference"]["source"]) != "opensim":
        ref, meta = build_reference(cfg)
        # The plant the other stages run: seated at the reference's first sample.
        physics = SitToStandPhysics.from_config(cfg["plant"], ref.seated_posture_deg())
        check = static_check(physics, ref, int(meta["seat_off_index"]))
        meta["static_check"] = check.as_dict()
        return write_reference(cfg, ref, meta, check, out_dir, "reference")
    settings, rises = recording_references(cfg)
    rows = [r.row() for r in rises]
    logger.info("%s", "\n".join(rise_list_lines(rows)))
    chosen = chosen_references(settings, rises)
    rises_csv = write_csv(out_dir / "rises.csv", pd.DataFrame(rows, columns=RISE_LIST_COLUMNS))
    if not settings.every_rise:
        item = chosen[0]
        result = write_reference(cfg, item.reference, item.meta, item.check, out_dir, "reference")
        return {**result, "rises": rows, "rises_csv": str(rises_csv)}
    written = {}
    for item in chosen:
        folder = rises_manifest_path(out_dir).parent / f"rise_{item.number}"
        name = f"reference_rise_{item.number}"
        written[item.number] = write_reference(
            cfg, item.reference, item.meta, item.check, folder, name
        )
    manifest = write_json(
        rises_manifest_path(out_dir),
        {
            "file": str(settings.path),
            "references": {str(k): f"rise_{k}/reference.npz" for k in written},
            "skipped": {str(r.number): r.problem for r in rises if r.problem is not None},
        },
    )
    for stale in ("reference.npz", "reference.csv", "reference_fig3.png", "reference_fig3.pdf"):
        (out_dir / stale).unlink(missing_ok=True)
    first = written[chosen[0].number]
    return {**first, "rises": rows, "rises_csv": str(rises_csv), "manifest": str(manifest),
            "references": written}  # fmt: skip


def write_reference(
    cfg: Mapping, ref: Reference, meta: dict, check: StaticCheck, out_dir: Path, name: str
) -> dict[str, Any]:
    """``reference.npz``, ``.csv`` and ``reference_fig3.png/pdf`` into ``out_dir`` and
    (when logging is enabled) ``<rerun_dir>/<name>.rrd``; the summary logged."""
    title = f"Sit-to-stand reference ({meta['source']}): angles and velocities"
    figure = reference_figure(ref, int(meta["seat_off_index"]), title)
    csv_bytes = reference_csv(ref)
    paths = {
        "npz": save_reference(out_dir / "reference.npz", ref, meta),
        "csv": atomic_write(out_dir / "reference.csv", lambda fh: fh.write(csv_bytes)),
    }
    for fmt, data in figure.items():
        paths[fmt] = atomic_write(
            out_dir / f"reference_fig3.{fmt}", lambda fh, data=data: fh.write(data)
        )
    logging_cfg = cfg["logging"]
    if logging_cfg["enabled"]:
        paths["rrd"] = Path(str(cfg["paths"]["rerun_dir"])) / f"{name}.rrd"
        with recording(
            paths["rrd"],
            blueprint=reference_blueprint(),
            application_id=str(logging_cfg["application_id"]),
        ) as rec:
            log_reference(rec, ref)
    lines = summary_lines(ref, meta, check)
    lines.append("  wrote " + ", ".join(str(p) for p in paths.values()))
    logger.info("%s", "\n".join(lines))
    return {
        "paths": {k: str(v) for k, v in paths.items()},
        "meta": meta,
        "com_outside_feet_m": check.com_outside_feet_m,
        "com_from_ankle_m": check.com_from_ankle_m,
        "cop_outside_s": check.cop.seconds_outside,
        "static_torque_nm": dict(zip(JOINTS, check.static_torque_nm.tolist(), strict=True)),
        "reference": ref,
    }
