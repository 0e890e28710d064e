"""rerun recordings read back with rerun.chunk.RrdReader: series, scene, video, training."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco's GL backend

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import rerun as rr  # noqa: E402
from rerun.chunk import RrdReader  # noqa: E402

from sts_repro.joints import JOINTS, SIDES  # noqa: E402
from sts_repro.logging.blueprints import reference_blueprint, training_blueprint  # noqa: E402
from sts_repro.logging.recording import (  # noqa: E402
    RecordingInputError,
    entity_components,
    recording,
)
from sts_repro.logging.reference import log_reference  # noqa: E402
from sts_repro.logging.rollout import write_evaluation_recording  # noqa: E402
from sts_repro.logging.series import GAINS  # noqa: E402
from sts_repro.logging.training import log_training_episodes, log_training_steps  # noqa: E402
from sts_repro.logging.video import (  # noqa: E402
    RenderBackendError,
    frame_indices,
    gl_backend,
    render_rollout_video,
)
from sts_repro.reference.trajectory import Reference  # noqa: E402
from tests.test_video import chain_model, fake_rollout  # noqa: E402

SCALARS = "Scalars:scalars"


@pytest.fixture(scope="module")
def gl():
    try:
        return gl_backend()
    except RenderBackendError as err:
        pytest.skip(f"no MuJoCo off-screen GL backend here: {err}")


def scalar_values(path, entity):
    """(times in s, values) of a scalar entity, concatenated over its chunks."""
    times, values = [], []
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        times.append(batch.column("sim_time").cast("int64").to_numpy() / 1e9)
        values.append(np.concatenate(batch.column(SCALARS).to_pylist()))
    order = np.argsort(np.concatenate(times))
    return np.concatenate(times)[order], np.concatenate(values)[order]


@pytest.fixture(scope="module")
def evaluation(gl, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("evaluate")
    model = chain_model()
    rollouts = [
        fake_rollout("pid", 1.0, seed=1),
        fake_rollout("rbf_mfac_td3", 1.0, gains=True, seed=2),
        fake_rollout("smc", 0.6, diverged_time_s=0.6, seed=3),
    ]
    videos = {
        r.controller: render_rollout_video(
            model, r, tmp / "videos" / f"{r.controller}.mp4", fps=30, width=160, height=120
        )
        for r in rollouts[:2]
    }
    path = write_evaluation_recording(
        tmp / "rerun" / "evaluate.rrd", rollouts, model=model, videos=videos, scene_rate_hz=50
    )
    return path, rollouts, videos, entity_components(path)


def test_time_series_per_joint_and_side_are_present_with_their_values(evaluation):
    path, rollouts, _, contents = evaluation
    for r in rollouts:
        k = r.t.size
        root = f"/evaluate/{r.controller}"
        for joint in JOINTS:
            assert contents[f"{root}/{joint}/angle_deg/reference"][SCALARS] == k
            for side in SIDES:
                for quantity in ("angle_deg", "error_deg", "torque_nm"):
                    assert contents[f"{root}/{joint}/{quantity}/{side}"][SCALARS] == k
            gains = [f"{root}/{joint}/gain_scale/{g}" for g in GAINS]
            if r.gain_scale is None:
                assert not any(g in contents for g in gains)
            else:
                assert all(contents[g][SCALARS] == k for g in gains)
        assert contents[f"{root}/phase"][SCALARS] == k
    # values survive the round trip: knee angle (left) in degrees and its error
    r = rollouts[0]
    t, angle = scalar_values(path, "/evaluate/pid/knee/angle_deg/left")
    np.testing.assert_allclose(t, r.t, atol=1e-9)
    np.testing.assert_allclose(angle, np.rad2deg(r.q[:, 1, 1]))
    _, error = scalar_values(path, "/evaluate/pid/knee/error_deg/left")
    np.testing.assert_allclose(error, np.rad2deg(r.q[:, 1, 1] - r.q_ref[:, 1]))


def test_events_mark_phase_changes_and_divergence(evaluation):
    _, rollouts, _, contents = evaluation
    pid_phases = np.unique(rollouts[0].phase).size
    assert contents["/evaluate/pid/events"]["TextLog:text"] == pid_phases
    smc_phases = np.unique(rollouts[2].phase).size
    assert contents["/evaluate/smc/events"]["TextLog:text"] == smc_phases + 1  # + divergence


def test_scene_has_static_geometry_and_body_transforms_at_the_scene_rate(evaluation):
    _, rollouts, _, contents = evaluation
    for r in rollouts:
        scene = f"/evaluate/{r.controller}/scene"
        n_poses = frame_indices(r.t, 50.0).size
        for body in ("shank", "thigh", "trunk"):
            assert contents[f"{scene}/{body}"]["Transform3D:translation"] == n_poses
            assert contents[f"{scene}/{body}"]["Transform3D:quaternion"] == n_poses
        assert "Capsules3D:lengths" in contents[f"{scene}/shank/shank"]
        assert "Cylinders3D:radii" in contents[f"{scene}/thigh/thigh"]
        assert "Boxes3D:half_sizes" in contents[f"{scene}/trunk/trunk"]
        assert "Ellipsoids3D:half_sizes" in contents[f"{scene}/trunk/head"]
        assert "Boxes3D:half_sizes" in contents[f"{scene}/world/floor"]
        assert f"{scene}/trunk/hidden" not in contents  # geom group 4 is not drawn


def test_video_asset_has_one_frame_reference_per_encoded_frame(evaluation):
    _, rollouts, videos, contents = evaluation
    for r in rollouts[:2]:
        entity = contents[f"/evaluate/{r.controller}/video"]
        assert entity["AssetVideo:blob"] == 1
        assert entity["AssetVideo:media_type"] == 1
        assert entity["VideoFrameReference:timestamp"] == videos[r.controller].frame_count
        assert videos[r.controller].frame_count == frame_indices(r.t, 30.0).size
    assert "/evaluate/smc/video" not in contents


def test_recording_carries_a_default_blueprint_and_one_recording(evaluation):
    path = evaluation[0]
    reader = RrdReader(path)
    assert len(reader.recordings()) == 1
    assert len(reader.blueprints()) == 1
    assert list(path.parent.iterdir()) == [path]  # no temp file left


def test_reference_recording(tmp_path):
    t = np.arange(1001) / 1000.0
    q = np.stack([np.sin(t), np.cos(t), t], axis=1)
    trunk = 0.5 * np.sin(t)
    ref = Reference(
        t, q, q * 2, q * 3, np.minimum((t * 5).astype(int), 4), trunk, trunk * 2, trunk * 3
    )
    path = tmp_path / "reference.rrd"
    with recording(path, blueprint=reference_blueprint()) as rec:
        log_reference(rec, ref)
    contents = entity_components(path)
    _, trunk_angle = scalar_values(path, "/reference/trunk/angle_deg")
    np.testing.assert_allclose(trunk_angle, np.rad2deg(trunk))
    for joint in (*JOINTS, "trunk"):
        for quantity in ("angle_deg", "velocity_deg_s", "acceleration_deg_s2"):
            assert contents[f"/reference/{joint}/{quantity}"][SCALARS] == t.size
    _, hip_velocity = scalar_values(path, "/reference/hip/velocity_deg_s")
    np.testing.assert_allclose(hip_velocity, np.rad2deg(2 * np.sin(t)))
    assert contents["/reference/events"]["TextLog:text"] == 5


def test_training_series_on_agent_step_and_episode_timelines(tmp_path):
    steps = np.arange(100)
    actor_loss = np.full((100, 3), np.nan)
    actor_loss[::2] = 1.0  # delayed actor updates: every other step
    rng = np.random.default_rng(0)
    path = tmp_path / "train_seed_0.rrd"
    with recording(path, blueprint=training_blueprint()) as rec:
        log_training_steps(
            rec,
            steps,
            {
                "reward": -rng.random((100, 3)),
                "critic_loss": rng.random((100, 3)),
                "actor_loss": actor_loss,
                "noise_std": np.full(100, 0.1),
                "gain_scale": 1 + 0.1 * rng.random((100, 3, 3)),
            },
        )
        log_training_episodes(
            rec, np.arange(2), {"return": -rng.random((2, 3))}, agent_step=np.array([49, 99])
        )
    contents = entity_components(path)
    for joint in JOINTS:
        assert contents[f"/train/step/reward/{joint}"][SCALARS] == 100
        assert contents[f"/train/step/actor_loss/{joint}"][SCALARS] == 50
        assert contents[f"/train/episode/return/{joint}"][SCALARS] == 2
        for gain in GAINS:
            assert contents[f"/train/step/gain_scale/{joint}/{gain}"][SCALARS] == 100
    assert contents["/train/step/noise_std"][SCALARS] == 100
    timelines = {
        chunk.entity_path: set(chunk.timeline_names)
        for chunk in RrdReader(path).stream().to_chunks()
        if not chunk.is_static
    }
    assert timelines["/train/episode/return/hip"] == {"episode", "agent_step"}
    assert timelines["/train/step/reward/hip"] == {"agent_step"}


def test_bad_rollout_names_the_field_and_writes_nothing(tmp_path):
    rollout = fake_rollout("pid", 0.1)
    rollout.torque = rollout.torque[:, 0]  # (K, 3) instead of (K, 2, 3)
    path = tmp_path / "evaluate.rrd"
    with pytest.raises(RecordingInputError, match=r"rollout 'pid': torque has shape \(101, 3\)"):
        write_evaluation_recording(path, [rollout])
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RecordingInputError, match="training series 'reward'"):
        with recording(path) as rec:
            log_training_steps(rec, np.arange(5), {"reward": np.zeros((5, 2))})
    assert list(tmp_path.iterdir()) == []


def test_recording_is_atomic(tmp_path):
    path = tmp_path / "x.rrd"
    with recording(path) as rec:
        rec.log("/a", rr.Scalars(1.0))
    before = path.read_bytes()
    with pytest.raises(RuntimeError, match="boom"):
        with recording(path) as rec:
            rec.log("/b", rr.Scalars(2.0))
            raise RuntimeError("boom")
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]


def test_scene_poses_compose_to_mujoco_geom_poses(tmp_path):
    """Body pose column (x) static geom offset reproduces MuJoCo's geom_xpos and xmat."""
    import mujoco
    from scipy.spatial.transform import Rotation

    model = chain_model()
    rollout = fake_rollout("pid", 0.2)
    path = write_evaluation_recording(tmp_path / "e.rrd", [rollout], model=model)
    rows: dict[str, dict] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        if "Transform3D:translation" in batch.schema.names:
            rows.setdefault(chunk.entity_path, {})[chunk.is_static] = (
                np.array([v[0] for v in batch.column("Transform3D:translation").to_pylist()]),
                np.array([v[0] for v in batch.column("Transform3D:quaternion").to_pylist()]),
            )
    k = int(frame_indices(rollout.t, 50.0)[7])  # the 8th logged pose
    data = mujoco.MjData(model)
    data.qpos[:] = rollout.qpos[k]
    mujoco.mj_kinematics(model, data)
    for geom in ("shank", "thigh", "trunk", "head"):
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, geom)
        body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g])
        body_t, body_q = rows[f"/evaluate/pid/scene/{body}"][False]
        geom_t, geom_q = rows[f"/evaluate/pid/scene/{body}/{geom}"][True]
        body_r = Rotation.from_quat(body_q[7])  # rerun quaternions are (x, y, z, w)
        np.testing.assert_allclose(
            body_t[7] + body_r.apply(geom_t[0]), data.geom_xpos[g], atol=1e-6
        )
        world_r = (body_r * Rotation.from_quat(geom_q[0])).as_matrix()
        np.testing.assert_allclose(world_r, data.geom_xmat[g].reshape(3, 3), atol=1e-6)


def test_diverged_rollout_with_nan_tail_is_drawn_up_to_its_last_finite_state(gl, tmp_path):
    model = chain_model()
    rollout = fake_rollout("smc", 0.3, diverged_time_s=0.25)
    rollout.qpos[251:] = np.nan
    rollout.q[251:] = np.nan
    video = render_rollout_video(
        model, rollout, tmp_path / "smc.mp4", fps=30, width=160, height=120
    )
    path = write_evaluation_recording(
        tmp_path / "e.rrd", [rollout], model=model, videos={"smc": video}
    )
    poses = [
        chunk
        for chunk in RrdReader(path).stream().to_chunks()
        if chunk.entity_path == "/evaluate/smc/scene/trunk" and not chunk.is_static
    ]
    assert len(poses) == 1
    translation = np.array(
        poses[0].to_record_batch().column("Transform3D:translation").to_pylist()
    )[:, 0]
    assert translation.shape == (16, 3) and np.isfinite(translation).all()
    np.testing.assert_allclose(translation[-1], translation[-3])  # frozen at t = 0.25 s
    contents = entity_components(path)
    assert contents["/evaluate/smc/video"]["VideoFrameReference:timestamp"] == video.frame_count
