"""The default blueprints: the layout a recording opens on in the rerun viewer.

- :func:`evaluation_blueprint`: a ``compare`` tab, then one tab per controller;
- :func:`reference_blueprint`: the reference's angles, velocities and accelerations;
- :func:`training_blueprint`: one view per training series.

The sweep's blueprint, built from the cells it logged, is in :mod:`sts_repro.logging.sweep`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun.blueprint as rrb

from sts_repro.joints import JOINTS
from sts_repro.logging.scene import SIM_TIME, entity_name
from sts_repro.logging.training import AGENT_STEP
from sts_repro.reference.trajectory import HUMAN_JOINTS


def _controller_tab(
    root: str, name: str, *, gains: bool, scene: bool, video: bool, eye: rrb.EyeControls3D | None
) -> rrb.Horizontal:
    rows = []
    for joint in JOINTS:
        views = [
            rrb.TimeSeriesView(origin=f"{root}/{joint}/angle_deg", name=f"{joint} angle (deg)"),
            rrb.TimeSeriesView(
                origin=f"{root}/{joint}/error_deg", name=f"{joint} error q-q_ref (deg)"
            ),
            rrb.TimeSeriesView(origin=f"{root}/{joint}/torque_nm", name=f"{joint} torque (Nm)"),
        ]
        if gains:
            views.append(
                rrb.TimeSeriesView(origin=f"{root}/{joint}/gain_scale", name=f"{joint} gain scale")
            )
        rows.append(rrb.Horizontal(*views))
    # The human's trunk and where the ground pushes on the feet (the plant, not the exo).
    rows.append(
        rrb.Horizontal(
            rrb.TimeSeriesView(origin=f"{root}/trunk/angle_deg", name="trunk angle (deg)"),
            rrb.TimeSeriesView(origin=f"{root}/trunk/torque_nm", name="trunk servo torque (Nm)"),
            rrb.TimeSeriesView(origin=f"{root}/cop_x_m", name="feet's centre of pressure x (m)"),
        )
    )
    series = rrb.Vertical(*rows, name="time series")
    side: list[rrb.View] = []
    if video:
        side.append(rrb.Spatial2DView(origin=f"{root}/video", name="video"))
    if scene:
        side.append(rrb.Spatial3DView(origin=f"{root}/scene", name="scene", eye_controls=eye))
    side.append(rrb.TextLogView(origin=f"{root}/events", name="events"))
    shares = [3.0] * (len(side) - 1) + [1.0]
    return rrb.Horizontal(
        series, rrb.Vertical(*side, row_shares=shares), column_shares=[3.0, 2.0], name=name
    )


def _compare_tab(prefix: str, controllers: Sequence[str]) -> rrb.Grid:
    roots = [f"/{prefix}/{entity_name(c, 'controller')}" for c in controllers]
    views = []
    for joint in JOINTS:
        angle = [f"{roots[0]}/{joint}/angle_deg/reference"]
        angle += [f"{r}/{joint}/angle_deg/right" for r in roots]
        views += [
            rrb.TimeSeriesView(origin="/", contents=angle, name=f"{joint} angle, right (deg)"),
            rrb.TimeSeriesView(
                origin="/",
                contents=[f"{r}/{joint}/error_deg/right" for r in roots],
                name=f"{joint} error, right (deg)",
            ),
            rrb.TimeSeriesView(
                origin="/",
                contents=[f"{r}/{joint}/torque_nm/right" for r in roots],
                name=f"{joint} torque, right (Nm)",
            ),
        ]
    return rrb.Grid(*views, grid_columns=3, name="compare")


def evaluation_blueprint(
    controllers: Sequence[str],
    *,
    prefix: str = "evaluate",
    with_gains: Sequence[str] = (),
    scene: bool = True,
    video: bool = True,
    eye: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> rrb.Blueprint:
    """Layout: a ``compare`` tab (right leg, all controllers per joint), then one tab per
    controller with angle/error/torque (and gain scales for ``with_gains``) per joint
    beside the video, the 3D scene and the phase events.

    ``eye`` = (position, look target, up) of the 3D view's camera, e.g. from
    :func:`~sts_repro.logging.scene.camera_eye`; None leaves rerun's default.
    """
    eye_controls = None
    if eye is not None:
        position, target, up = (tuple(float(x) for x in v) for v in eye)
        eye_controls = rrb.EyeControls3D(position=position, look_target=target, eye_up=up)
    tabs = [_compare_tab(prefix, controllers)] if len(controllers) > 1 else []
    for c in controllers:
        root = f"/{prefix}/{entity_name(c, 'controller')}"
        tabs.append(
            _controller_tab(
                root, c, gains=c in with_gains, scene=scene, video=video, eye=eye_controls
            )
        )
    return rrb.Blueprint(
        rrb.Tabs(*tabs, active_tab=0),
        rrb.TimePanel(timeline=SIM_TIME, state="expanded"),
        collapse_panels=False,
    )


def reference_blueprint(*, prefix: str = "reference") -> rrb.Blueprint:
    """Layout: per joint, the trunk and the arms, angle, velocity and acceleration of the
    reference;
    phases below."""
    rows = [
        rrb.Horizontal(
            rrb.TimeSeriesView(origin=f"/{prefix}/{joint}/angle_deg", name=f"{joint} angle (deg)"),
            rrb.TimeSeriesView(
                origin=f"/{prefix}/{joint}/velocity_deg_s", name=f"{joint} velocity (deg/s)"
            ),
            rrb.TimeSeriesView(
                origin=f"/{prefix}/{joint}/acceleration_deg_s2",
                name=f"{joint} acceleration (deg/s^2)",
            ),
        )
        for joint in (*JOINTS, *HUMAN_JOINTS)
    ]
    rows.append(
        rrb.Horizontal(
            rrb.TimeSeriesView(origin=f"/{prefix}/phase", name="phase index"),
            rrb.TextLogView(origin=f"/{prefix}/events", name="phases"),
        )
    )
    return rrb.Blueprint(rrb.Vertical(*rows), rrb.TimePanel(timeline=SIM_TIME))


def training_blueprint(
    step_series: Sequence[str] = ("reward", "critic_loss", "actor_loss", "noise_std", "gain_scale"),
    episode_series: Sequence[str] = ("return",),
    *,
    prefix: str = "train",
) -> rrb.Blueprint:
    """Layout: one time-series view per training series, per-episode views first; the
    time panel opens on ``agent_step`` (per-episode rows carry it too, see
    :func:`log_training_episodes`)."""
    views = [
        rrb.TimeSeriesView(origin=f"/{prefix}/episode/{n}", name=f"{n} (per episode)")
        for n in episode_series
    ]
    views += [
        rrb.TimeSeriesView(origin=f"/{prefix}/step/{n}", name=f"{n} (per agent step)")
        for n in step_series
    ]
    return rrb.Blueprint(rrb.Grid(*views), rrb.TimePanel(timeline=AGENT_STEP))
