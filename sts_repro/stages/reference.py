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
run leaves no partial artifact. The stage also checks the reference on the plant it
will start (seated at the reference's first sample), from seat-off on, or from where the
plant's hips leave the seat if that comes first, when the seat carries nothing: in the
static sense (each sample as a posture at rest) how far the whole-body centre of mass
leaves the feet and the torques holding each posture needs,
``b(q)`` of :meth:`~sts_repro.task.SitToStandPhysics.closed_loop_dynamics` at zero
velocity (per side, gravity only), and the trunk's; and, by inverse dynamics of the
motion itself, where the ground reaction acts: the centre of pressure of the feet
against their soles (:func:`sts_repro.ground.reference_centre_of_pressure`).
"""

from __future__ import annotations

import io
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sts_repro.artifacts import atomic_write
from sts_repro.ground import CentreOfPressure, reference_centre_of_pressure
from sts_repro.joints import JOINTS
from sts_repro.logging.blueprints import reference_blueprint
from sts_repro.logging.recording import recording
from sts_repro.logging.reference import log_reference
from sts_repro.reference.io import save_reference
from sts_repro.reference.trajectory import HUMAN_JOINTS, PHASES, REFERENCE_JOINTS, Reference
from sts_repro.runs.subject import build_reference
from sts_repro.task import SitToStandPhysics

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class StaticCheck:
    """The reference held as postures on the plant, from when the seat carries nothing."""

    com_outside_feet_m: float  # largest distance of the COM outside [heel, toe] (0 inside)
    com_from_ankle_m: float  # largest |COM x - ankle x|
    com_x_range_m: tuple[float, float]
    support_x_m: tuple[float, float]
    static_torque_nm: np.ndarray  # (3,) max |b| per joint, per side
    static_torque_time_s: np.ndarray  # (3,) when it occurs
    torque_limit_nm: np.ndarray  # (3,)
    trunk_torque_nm: float  # max |b| at the lumbar joint: the trunk servo's gravity support
    cop: CentreOfPressure  # by inverse dynamics of the motion
    feet_only_from_s: float  # the check's start: seat-off or the hips' lift-off, if earlier
    hips_leave_seat_s: float | None  # the seat contacts first above the seat top (None: never)

    def as_dict(self) -> dict[str, Any]:
        return {
            "cop_outside_s": self.cop.seconds_outside,
            "cop_outside_max_m": self.cop.max_distance_outside_m,
            "cop_x_range_m": [float(np.nanmin(self.cop.x)), float(np.nanmax(self.cop.x))],
            "trunk_static_torque_nm": self.trunk_torque_nm,
            "feet_only_from_s": self.feet_only_from_s,
            "hips_leave_seat_s": self.hips_leave_seat_s,
            "com_outside_feet_m": self.com_outside_feet_m,
            "com_from_ankle_m": self.com_from_ankle_m,
            "com_x_range_m": list(self.com_x_range_m),
            "support_x_m": list(self.support_x_m),
            "static_torque_nm": dict(zip(JOINTS, self.static_torque_nm.tolist(), strict=True)),
            "static_torque_time_s": dict(
                zip(JOINTS, self.static_torque_time_s.tolist(), strict=True)
            ),
            "torque_limit_nm": dict(zip(JOINTS, self.torque_limit_nm.tolist(), strict=True)),
        }


# How far above the seat top the thigh contacts must be for the seat to carry nothing, m.
# MuJoCo's default contact margin is 0, so any gap means no seat force.
SEAT_CLEARANCE_M = 1e-3


def hips_leave_seat_index(
    physics, ref: Reference, clearance_m: float = SEAT_CLEARANCE_M
) -> int | None:
    """First sample at which both thigh contacts are ``clearance_m`` above the seat top.

    The phase rule puts seat-off at the hip's peak flexion. Where the reference's knee and
    ankle change while the hips are still on the seat (a recording whose segment lengths
    or foot pitch differ from the plant's), they lift the plant's hips off the seat
    before that: from then on the feet carry the whole body, and the check must start
    there. None when the contacts never clear the seat.
    """
    model, data = physics.model, physics.named.data
    top_z = float(data.geom_xpos["seat"][2] + model.geom_size[model.name2id("seat", "geom")][2])
    radius = np.array(
        [model.geom_size[model.name2id(f"seat_contact_{s}", "geom")][0] for s in ("l", "r")]
    )
    for i in range(len(ref)):
        physics.set_posture(ref.q[i], ref.trunk_q[i], ref.arm_q[i])
        bottoms = np.array([data.geom_xpos[f"seat_contact_{s}"][2] for s in ("l", "r")]) - radius
        if bottoms.min() > top_z + clearance_m:
            return i
    return None


def static_check(physics, ref: Reference, seat_off_index: int) -> StaticCheck:
    """Centre of mass, static joint torques and the centre of pressure of every sample
    from seat-off on, or from where the hips leave the seat if that comes first (see
    :func:`hips_leave_seat_index`)."""
    heel, toe = (float(v) for v in physics.support_x_range())
    lift_off = hips_leave_seat_index(physics, ref)
    start = seat_off_index if lift_off is None else min(seat_off_index, lift_off)
    idx = np.arange(start, len(ref))
    com_x = np.empty(idx.size)
    ankle_x = np.empty(idx.size)
    torque = np.empty((idx.size, 3))
    trunk_torque = np.empty(idx.size)
    ankle_anchor = physics.named.data.xanchor
    bias = physics.data.qfrc_bias
    for n, i in enumerate(idx):
        physics.set_posture(ref.q[i], ref.trunk_q[i], ref.arm_q[i])  # at rest: b is gravity
        com_x[n] = physics.center_of_mass()[0]
        ankle_x[n] = ankle_anchor["ankle_l"][0]
        torque[n] = physics.closed_loop_dynamics()[1]
        trunk_torque[n] = bias[physics.trunk_dof_index]
    outside = np.maximum(0.0, np.maximum(heel - com_x, com_x - toe))
    peak = np.argmax(np.abs(torque), axis=0)
    qpos, qvel, qacc = physics.reference_states(ref)
    after = slice(start, None)
    cop = reference_centre_of_pressure(
        physics.model.ptr, ref.t[after], qpos[after], qvel[after], qacc[after]
    )
    return StaticCheck(
        com_outside_feet_m=float(outside.max()),
        com_from_ankle_m=float(np.max(np.abs(com_x - ankle_x))),
        com_x_range_m=(float(com_x.min()), float(com_x.max())),
        support_x_m=(heel, toe),
        static_torque_nm=np.abs(torque[peak, np.arange(3)]),
        static_torque_time_s=ref.t[idx[peak]],
        torque_limit_nm=np.asarray(physics.torque_limits_nm(), dtype=float),
        trunk_torque_nm=float(np.abs(trunk_torque).max()),
        cop=cop,
        feet_only_from_s=float(ref.t[start]),
        hips_leave_seat_s=None if lift_off is None else float(ref.t[lift_off]),
    )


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
    """Build, check and write the reference; return paths, meta and the check numbers.

    Raises
    ------
    ReferenceDataError
        For bad input (OpenSim file, settings); nothing is written then.
    """
    ref, meta = build_reference(cfg)
    # The plant the other stages run: seated at the reference's first sample.
    physics = SitToStandPhysics.from_config(cfg["plant"], ref.seated_posture_deg())
    check = static_check(physics, ref, int(meta["seat_off_index"]))
    meta["static_check"] = check.as_dict()

    out_dir = Path(str(cfg["paths"]["reference_dir"]))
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
        paths["rrd"] = Path(str(cfg["paths"]["rerun_dir"])) / "reference.rrd"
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
