"""A closed-loop rollout in a recording: its time series, events, 3D scene and video.

On timeline ``sim_time`` (a duration, s)::

    /<prefix>/<controller>/<joint>/angle_deg/{right,left,reference}
    /<prefix>/<controller>/<joint>/error_deg/{right,left}      e = q - q_ref (the paper's e1)
    /<prefix>/<controller>/<joint>/torque_nm/{right,left}
    /<prefix>/<controller>/<joint>/gain_scale/{k1,k2,Kr}        (scheduled controllers)
    /<prefix>/<controller>/<joint>/estimator/{h_sq,f_hat,f_true}/{right,left}
        ||h||^2, F-hat and the lumped F = qdd - a tau (RBF-MFAC runs, error unit/s^2)
    /<prefix>/<controller>/phase                                 index into PHASES
    /<prefix>/<controller>/events                                phase changes, divergence
    /<prefix>/<controller>/trunk/{angle_deg/{reference,human},torque_nm/human}
    /<prefix>/<controller>/cop_x_m/{feet,heel,toe}               the feet's centre of pressure
    /<prefix>/<controller>/scene/<body>[/<geom>]                 3D scene (scene.py)
    /<prefix>/<controller>/video                                 AssetVideo + frame references

where ``<controller>`` is the run's name (``Rollout.run_name``: ``proposed_seed<k>``
for one seed of a scheduled controller).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr

from sts_repro.joints import JOINTS, SIDES
from sts_repro.logging.blueprints import evaluation_blueprint
from sts_repro.logging.recording import APPLICATION_ID, RecordingInputError, recording
from sts_repro.logging.scene import SIM_TIME, camera_eye, entity_name, log_scene
from sts_repro.logging.series import (
    GAIN_RGB,
    GAINS,
    REFERENCE_RGB,
    log_phase_events,
    log_series,
    require_shape,
    series_color,
)
from sts_repro.logging.video import Video, frame_indices

if TYPE_CHECKING:
    from sts_repro.evaluation.rollout import EstimateRecord, Rollout
    from sts_repro.ground import CentreOfPressure


def log_rollout(
    rec: rr.RecordingStream,
    rollout: Rollout,
    *,
    prefix: str = "evaluate",
    color_index: int = 0,
    model: Any | None = None,
    video: Video | None = None,
    scene_rate_hz: float = 50.0,
    series_rate_hz: float | None = None,
) -> str:
    """Log one closed-loop rollout under ``/<prefix>/<run name>``; returns that path.

    Parameters
    ----------
    rollout : the record; its arrays are checked for shape before anything is logged.
    color_index : the controller's colour in the palette (keep it fixed per controller
        so a comparison view tells them apart).
    model : mujoco.MjModel whose bodies are posed from ``qpos`` for the 3D scene;
        without it no scene is logged.
    video : the rollout's rendered video (:func:`~sts_repro.logging.video.render_video`),
        logged as an asset with one frame reference per frame on ``sim_time``.
    scene_rate_hz : rate of the body-pose columns.
    series_rate_hz : rate of the time series; None logs every sample (1 kHz).
    """
    name = rollout.run_name
    owner = f"rollout {name!r}"
    root = f"/{prefix}/{entity_name(name, 'controller')}"
    t = require_shape("t", rollout.t, (None,), owner).astype(float)
    k = t.size
    q = require_shape("q", rollout.q, (k, 2, 3), owner)
    q_ref = require_shape("q_ref", rollout.q_ref, (k, 3), owner)
    torque = require_shape("torque", rollout.torque, (k, 2, 3), owner)
    phase = require_shape("phase", rollout.phase, (k,), owner).astype(int)
    gains = rollout.gain_scale
    if gains is not None:
        gains = require_shape("gain_scale", gains, (k, 3, 3), owner)
    idx = slice(None) if series_rate_hz is None else frame_indices(t, series_rate_hz)
    time = rr.TimeColumn(SIM_TIME, duration=t[idx])
    color = series_color(color_index)
    gains = None if gains is None else gains[idx]
    _log_joints(rec, root, name, time, q[idx], q_ref[idx], torque[idx], gains, color_index)
    if rollout.estimate is not None:
        _log_estimator(rec, root, name, time, rollout.estimate, k, idx, color_index)
    log_series(rec, f"{root}/phase", time, phase[idx].astype(float), name="phase", color=color)
    log_phase_events(rec, f"{root}/events", t, phase)
    if rollout.trunk is not None:
        _log_trunk(rec, f"{root}/trunk", name, time, rollout, k, idx, color)
    if rollout.cop is not None:
        _log_centre_of_pressure(rec, f"{root}/cop_x_m", name, rollout.cop, color)
    if rollout.diverged and rollout.diverged_time_s is not None:
        _log_divergence(rec, f"{root}/events", float(rollout.diverged_time_s))
    if model is not None:
        qpos = require_shape("qpos", rollout.qpos, (k, model.nq), owner)
        log_scene(rec, model, qpos, t, f"{root}/scene", rate_hz=scene_rate_hz)
    if video is not None:
        log_video(rec, f"{root}/video", video)
    return root


def _log_joints(
    rec: rr.RecordingStream,
    root: str,
    name: str,
    time: rr.TimeColumn,
    q: np.ndarray,
    q_ref: np.ndarray,
    torque: np.ndarray,
    gains: np.ndarray | None,
    color_index: int,
) -> None:
    """Per joint type: the reference angle, each leg's angle, error and torque, and the
    gain scales of a scheduled run (``q``, ``q_ref`` in rad, already at the series rate)."""
    q_deg, ref_deg = np.rad2deg(q), np.rad2deg(q_ref)
    err_deg = q_deg - ref_deg[:, None, :]
    for j, joint in enumerate(JOINTS):
        base = f"{root}/{joint}"
        log_series(
            rec,
            f"{base}/angle_deg/reference",
            time,
            ref_deg[:, j],
            name="reference",
            color=REFERENCE_RGB,
            width=2.5,
        )
        for s, side in enumerate(SIDES):
            color = series_color(color_index, side)
            label = f"{name} {side}"
            log_series(
                rec, f"{base}/angle_deg/{side}", time, q_deg[:, s, j], name=label, color=color
            )
            log_series(
                rec, f"{base}/error_deg/{side}", time, err_deg[:, s, j], name=label, color=color
            )
            log_series(
                rec, f"{base}/torque_nm/{side}", time, torque[:, s, j], name=label, color=color
            )
        if gains is not None:
            for g, gain in enumerate(GAINS):
                log_series(
                    rec,
                    f"{base}/gain_scale/{gain}",
                    time,
                    gains[:, j, g],
                    name=gain,
                    color=GAIN_RGB[g],
                )


def _log_estimator(
    rec: rr.RecordingStream,
    root: str,
    name: str,
    time: rr.TimeColumn,
    estimate: EstimateRecord,
    k: int,
    idx: slice | np.ndarray,
    color_index: int,
) -> None:
    """The RBF estimator's ``||h||^2``, F-hat and lumped F per joint and leg."""
    for quantity in ("h_sq", "f_hat", "f_true"):
        values = require_shape(
            quantity, getattr(estimate, quantity), (k, 2, 3), f"rollout {name!r}"
        )
        for j, joint in enumerate(JOINTS):
            for s, side in enumerate(SIDES):
                log_series(
                    rec,
                    f"{root}/{joint}/estimator/{quantity}/{side}",
                    time,
                    values[idx][:, s, j],
                    name=f"{name} {quantity} {side}",
                    color=series_color(color_index, side),
                )


def _log_trunk(
    rec: rr.RecordingStream,
    base: str,
    name: str,
    time: rr.TimeColumn,
    rollout: Rollout,
    k: int,
    idx: slice | np.ndarray,
    color: Sequence[int],
) -> None:
    """The human's trunk: the lumbar angle its own servo tracks, and that servo's torque."""
    trunk = {
        key: require_shape(key, getattr(rollout, key), (k,), f"rollout {name!r}")
        for key in ("trunk", "trunk_ref", "trunk_torque")
    }
    log_series(
        rec,
        f"{base}/angle_deg/reference",
        time,
        np.rad2deg(trunk["trunk_ref"][idx]),
        name="reference",
        color=REFERENCE_RGB,
        width=2.5,
    )
    log_series(
        rec,
        f"{base}/angle_deg/human",
        time,
        np.rad2deg(trunk["trunk"][idx]),
        name=name,
        color=color,
    )
    log_series(
        rec, f"{base}/torque_nm/human", time, trunk["trunk_torque"][idx], name=name, color=color
    )


def _log_centre_of_pressure(
    rec: rr.RecordingStream, base: str, name: str, cop: CentreOfPressure, color: Sequence[int]
) -> None:
    """The feet's centre of pressure x on its own clock, with the soles' heel and toe."""
    cop_time = rr.TimeColumn(SIM_TIME, duration=cop.t)
    log_series(rec, f"{base}/feet", cop_time, cop.x, name=name, color=color)
    for edge, x in (("heel", cop.support.heel_x_m), ("toe", cop.support.toe_x_m)):
        log_series(
            rec,
            f"{base}/{edge}",
            cop_time,
            np.full(cop.t.size, x),
            name=edge,
            color=REFERENCE_RGB,
        )


def _log_divergence(rec: rr.RecordingStream, entity: str, diverged_at_s: float) -> None:
    """A warning row at the time the run diverged."""
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn(SIM_TIME, duration=[diverged_at_s])],
        columns=rr.TextLog.columns(text=[f"diverged at {diverged_at_s:.3f} s"], level=["WARN"]),
    )


def log_video(rec: rr.RecordingStream, entity: str, video: Video) -> int:
    """Log ``video`` as an ``AssetVideo`` with a frame reference at each frame's sim time.

    The frame timestamps are read back from the MP4 (what the viewer will seek to);
    returns the number of frame references.
    """
    asset = rr.AssetVideo(path=video.path)
    rec.log(entity, asset, static=True)
    timestamps_ns = asset.read_frame_timestamps_nanos()
    if timestamps_ns.size != video.frame_count:
        raise RecordingInputError(
            f"{video.path}: the file has {timestamps_ns.size} frames, "
            f"the render reported {video.frame_count}"
        )
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn(SIM_TIME, duration=video.frame_times_s)],
        columns=rr.VideoFrameReference.columns_nanos(timestamps_ns),
    )
    return int(timestamps_ns.size)


def write_evaluation_recording(
    path: str | os.PathLike[str],
    rollouts: Sequence[Rollout],
    *,
    model: Any | None = None,
    videos: Mapping[str, Video] | None = None,
    prefix: str = "evaluate",
    scene_rate_hz: float = 50.0,
    series_rate_hz: float | None = None,
    application_id: str = APPLICATION_ID,
    recording_id: str | None = None,
    camera: str = "side",
) -> Path:
    """Write one ``.rrd`` with every rollout, its scene and its video (if in ``videos``,
    keyed by run name) under ``/<prefix>/<run name>``, with
    :func:`evaluation_blueprint`; the 3D view starts at ``camera``'s pose (if the model
    has it). Returns ``path``."""
    names = [r.run_name for r in rollouts]
    if len(set(names)) != len(names):
        raise RecordingInputError(f"run names must be unique, got {names}")
    videos = dict(videos or {})
    unknown = sorted(set(videos) - set(names))
    if unknown:
        raise RecordingInputError(f"videos given for unknown controllers: {', '.join(unknown)}")
    blueprint = evaluation_blueprint(
        names,
        prefix=prefix,
        with_gains=[r.run_name for r in rollouts if r.gain_scale is not None],
        scene=model is not None,
        video=bool(videos),
        eye=None
        if model is None or not rollouts
        else camera_eye(model, rollouts[0].qpos[0], camera),
    )
    with recording(
        path, blueprint=blueprint, application_id=application_id, recording_id=recording_id
    ) as rec:
        for i, rollout in enumerate(rollouts):
            log_rollout(
                rec,
                rollout,
                prefix=prefix,
                color_index=i,
                model=model,
                video=videos.get(rollout.run_name),
                scene_rate_hz=scene_rate_hz,
                series_rate_hz=series_rate_hz,
            )
    return Path(path)
