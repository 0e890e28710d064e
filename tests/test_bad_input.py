"""Bad input to the stages: one line on stderr naming the problem, a non-zero exit, and no
artifact written.

Most cases run a stage's ``run(cfg)`` through :func:`pipelines._stage.run_stage` in this
process (what ``python -m pipelines.<stage>`` does after Hydra composes the config); a few
run the real entry point as a subprocess (about 3 s of imports each), including the one
case Hydra itself rejects before any stage code runs (an unknown config group option).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from pipelines._stage import run_stage

from .conftest import CONF_DIR, ROOT
from .test_reference_opensim import BAD_FILES, COLUMNS, write_mot

# Hydra's own bookkeeping (its run and sweep directories) is not a stage artifact.
HYDRA_DIRS = ("hydra", os.path.join("sweep", "jobs"))


def files_under(root: Path) -> set[str]:
    if not root.exists():
        return set()
    return {
        str(p.relative_to(root))
        for p in root.rglob("*")
        if p.is_file() and not str(p.relative_to(root)).startswith(HYDRA_DIRS)
    }


def compose_stage(config_name: str, artifacts: Path, *overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(
            config_name=config_name, overrides=[f"paths.artifacts_dir={artifacts}", *overrides]
        )


def assert_one_line(stderr: str, *needles: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: "), lines[0]
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def fails_in_process(capsys, stage: str, run, cfg, out_dir, artifacts: Path, *needles) -> str:
    """Run ``run(cfg)`` the way the entry point does; assert exit 2, one line, no artifact."""
    before = files_under(artifacts)
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:
        run_stage(stage, run, cfg, str(out_dir))
    assert exit_info.value.code == 2
    line = assert_one_line(capsys.readouterr().err, f"error: {stage}: ", *needles)
    assert files_under(artifacts) == before
    return line


def fails_as_subprocess(module: str, artifacts: Path, *overrides: str, needles=()) -> str:
    before = files_under(artifacts)
    done = subprocess.run(
        [sys.executable, "-m", module, f"paths.artifacts_dir={artifacts}", *overrides],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, "MUJOCO_GL": "egl"},
        timeout=300,
    )
    assert done.returncode != 0, done.stdout
    line = assert_one_line(done.stderr, *needles)
    assert files_under(artifacts) == before
    return line


@pytest.fixture(scope="module")
def artifacts(tmp_path_factory) -> Path:
    """An artifacts directory holding only a reference made by the reference stage."""
    from sts_repro.stages.reference import run as reference_run

    root = tmp_path_factory.mktemp("artifacts")
    reference_run(compose_stage("reference", root))
    for path in list(root.rglob("*")):  # keep the reference .npz only
        if path.is_file() and path.name != "reference.npz":
            path.unlink()
    return root


def evaluate(artifacts: Path, *overrides: str):
    return compose_stage(
        "evaluate", artifacts, "evaluation.duration_s=1.0", "logging.enabled=false", *overrides
    )


def evaluate_fails(capsys, artifacts: Path, overrides, *needles) -> str:
    from sts_repro.stages.evaluate import run

    cfg = evaluate(artifacts, *overrides)
    return fails_in_process(
        capsys, "evaluate", run, cfg, cfg.paths.evaluation_dir, artifacts, *needles
    )


# -- malformed .mot files ------------------------------------------------------------------


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_malformed_mot_file(tmp_path, capsys, case):
    from sts_repro.stages.reference import run

    kwargs, expected = BAD_FILES[case]
    bad = write_mot(tmp_path / "bad.mot", **kwargs)
    cfg = compose_stage(
        "reference", tmp_path / "artifacts", "reference=opensim", f"reference.opensim.path={bad}"
    )
    fails_in_process(
        capsys, "reference", run, cfg, cfg.paths.reference_dir, tmp_path, str(bad), expected
    )
    assert not (tmp_path / "artifacts").exists()


def test_malformed_mot_file_through_the_entry_point(tmp_path):
    bad = write_mot(tmp_path / "bad.mot", columns=tuple(c for c in COLUMNS if c != "hip_flexion_l"))
    fails_as_subprocess(
        "pipelines.reference",
        tmp_path / "artifacts",
        "reference=opensim",
        f"reference.opensim.path={bad}",
        "reference.opensim.side=left",
        needles=(f"error: reference: {bad}: missing column 'hip_flexion_l'",),
    )
    assert files_under(tmp_path / "artifacts") == set()


# -- unknown names -------------------------------------------------------------------------


def test_unknown_controller_name(artifacts):
    # Hydra rejects the config group option before any stage code runs.
    line = fails_as_subprocess(
        "pipelines.evaluate",
        artifacts,
        "controller=nosuch",
        needles=("error: config: ", "controller/nosuch", "available: ", "pid"),
    )
    assert "\t" not in line


def test_unknown_controller_in_evaluation_only(capsys, artifacts):
    evaluate_fails(capsys, artifacts, ["evaluation.only=[pid,nosuch]"], "evaluation.only", "nosuch")


def test_controller_target_that_is_not_a_class(capsys, artifacts):
    evaluate_fails(
        capsys,
        artifacts,
        ["controller=pid", "controller._target_=os.system"],
        "controller._target_='os.system': Located non-class",
    )


def test_unknown_disturbance_joint_in_evaluate(capsys, artifacts):
    evaluate_fails(
        capsys,
        artifacts,
        ["controller=pid", "disturbance.joint=foo"],
        "disturbance.joint: unknown joint 'foo'",
    )


@pytest.mark.parametrize(
    ("overrides", "expected"),
    [
        (
            ["sweep.controller=nosuch", "disturbance.joint=hip"],
            "sweep.controller='nosuch': expected one of pid, lqr, smc, mfac, proposed",
        ),
        (
            ["sweep.controller=pid", "disturbance.joint=foo", "disturbance.magnitude_nm=3"],
            "disturbance.joint: unknown joint 'foo'",
        ),
    ],
    ids=["controller", "joint"],
)
def test_unknown_name_in_a_sweep_cell(capsys, artifacts, overrides, expected):
    from sts_repro.stages import sweep

    cfg = compose_stage("sweep", artifacts, *overrides, "evaluation.duration_s=1.0")
    fails_in_process(
        capsys,
        "sweep cell",
        sweep.run,
        cfg,
        f"{cfg.paths.sweep_dir}/cells_timing",
        artifacts,
        expected,
    )


def test_unknown_joint_in_a_gain(capsys, artifacts):
    evaluate_fails(
        capsys, artifacts, ["controller=pid", "+controller.kp.foo=1"], "controller.kp", "'foo'"
    )


# -- gains and limits ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "controller, override, expected",
    [
        ("pid", "controller.kp.hip=-1", "controller.kp.hip=-1 must be > 0"),
        ("pid", "controller.kp.hip=0", "controller.kp.hip=0 must be > 0"),
        ("pid", "controller.kd.knee=-3", "controller.kd.knee=-3 must be >= 0"),
        ("lqr", "controller.r.knee=0", "controller.r.knee=0 must be > 0"),
        ("smc", "controller.k.ankle=-2", "controller.k.ankle=-2 must be > 0"),
        ("mfac", "controller.k1.hip=0", "controller.k1.hip=0 must be > 0"),
    ],
)
def test_nonpositive_gain(capsys, artifacts, controller, override, expected):
    evaluate_fails(capsys, artifacts, [f"controller={controller}", override], expected)


def test_negative_gain_through_the_entry_point(artifacts):
    fails_as_subprocess(
        "pipelines.evaluate",
        artifacts,
        "controller=pid",
        "controller.kp.hip=-1",
        "evaluation.duration_s=1.0",
        "logging.enabled=false",
        needles=("error: evaluate: controller.kp.hip=-1 must be > 0",),
    )


@pytest.mark.parametrize(
    "override", ["plant.torque_limit_nm.knee=-5", "plant.torque_limit_nm.hip=0"]
)
def test_inverted_or_zero_torque_limit(capsys, artifacts, override):
    key = override.split("=")[0]
    evaluate_fails(capsys, artifacts, ["controller=pid", override], key, "tau_min = -tau_max")


# -- time steps ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "override, expected",
    [
        ("plant.physics.timestep_s=0.0015", "the physics timestep 0.0015 s"),
        ("evaluation.control_timestep_s=0.0205", "agent step 0.0205 s"),
    ],
)
def test_physics_timestep_that_does_not_divide_the_agent_step(
    capsys, artifacts, override, expected
):
    evaluate_fails(capsys, artifacts, ["controller=pid", override], expected, "does not divide")


def test_physics_timestep_that_does_not_divide_the_training_agent_step(capsys, artifacts, tmp_path):
    from sts_repro.stages.train import run

    out_dir = tmp_path / "seed_0"
    cfg = compose_stage(
        "train",
        artifacts,
        f"train.out_dir={out_dir}",
        "env.control_timestep_s=0.0205",
        "logging.enabled=false",
    )
    fails_in_process(capsys, "train", run, cfg, out_dir, artifacts, "does not divide")
    assert files_under(out_dir) == set()  # at most an empty directory


def test_physics_timestep_other_than_the_reference_rate(capsys, artifacts):
    evaluate_fails(
        capsys,
        artifacts,
        ["controller=pid", "plant.physics.timestep_s=0.002"],
        "reference sampled every 0.001 s but the physics steps 0.002 s",
    )


# -- disturbance window --------------------------------------------------------------------


@pytest.mark.parametrize(
    "overrides, expected",
    [
        (["disturbance.start_s=0.5"], "disturbance window [0.5, 1.5] s"),
        (["disturbance.start_s=-1"], "disturbance.start_s=-1.0 must be >= 0"),
        (["disturbance.start_s=0.2", "disturbance.duration_s=0"], "disturbance.duration_s=0.0"),
    ],
)
def test_disturbance_window_outside_the_episode(capsys, artifacts, overrides, expected):
    evaluate_fails(
        capsys, artifacts, ["controller=pid", "disturbance.joint=hip", *overrides], expected
    )


# -- input artifacts -----------------------------------------------------------------------


def test_reference_artifact_of_an_older_format(capsys, artifacts, tmp_path):
    old = tmp_path / "old"
    (old / "reference").mkdir(parents=True)
    with np.load(artifacts / "reference" / "reference.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays["format_version"] = np.asarray(0)
    np.savez(old / "reference" / "reference.npz", **arrays)
    evaluate_fails(
        capsys,
        old,
        ["controller=pid", f"paths.artifacts_dir={old}"],
        "reference.npz: format_version 0",
    )


def test_missing_reference_artifact(capsys, tmp_path):
    evaluate_fails(capsys, tmp_path, ["controller=pid"], "reference.npz", "not found")


def policy_dir(root: Path, policy_bytes: bytes | None, meta: dict | None) -> Path:
    """``<root>/seed_0/`` with the given ``policy.pt`` bytes and ``policy.json``."""
    seed = root / "seed_0"
    seed.mkdir(parents=True)
    if policy_bytes is not None:
        (seed / "policy.pt").write_bytes(policy_bytes)
    if meta is not None:
        (seed / "policy.json").write_text(json.dumps(meta))
    return root


@pytest.fixture()
def policy_meta():
    from sts_repro.rl.env import OBSERVATION_NAMES
    from sts_repro.rl.policy import POLICY_FORMAT

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        train = compose(config_name="train")
    return {
        "format": POLICY_FORMAT,
        "network": str(train.td3.network),
        "actor_hidden": list(train.td3.actor_hidden),
        "activation": str(train.td3.activation),
        "env": {"obs_scale": {n: 1.0 for n in OBSERVATION_NAMES}},
    }


def proposed(training_dir: Path) -> list[str]:
    return [
        "controller=proposed",
        "controller.scheduler.seeds=[0]",
        f"paths.training_dir={training_dir}",
    ]


def test_missing_policy_file(capsys, artifacts, tmp_path, policy_meta):
    training = policy_dir(tmp_path / "training", None, policy_meta)
    evaluate_fails(capsys, artifacts, proposed(training), "seed_0/policy.pt", "run `make train`")


def test_corrupt_policy_description(capsys, artifacts, tmp_path):
    training = policy_dir(tmp_path / "training", b"\x00" * 16, None)
    (training / "seed_0" / "policy.json").write_text("{not json")
    evaluate_fails(capsys, artifacts, proposed(training), "policy.json: not valid JSON")


def test_corrupt_policy_file_through_the_entry_point(artifacts, tmp_path, policy_meta):
    training = policy_dir(tmp_path / "training", b"not a torch file" * 8, policy_meta)
    fails_as_subprocess(
        "pipelines.evaluate",
        artifacts,
        *proposed(training),
        "evaluation.duration_s=1.0",
        "logging.enabled=false",
        needles=("error: evaluate: ", "seed_0/policy.pt: not a weights-only loadable state dict"),
    )


# -- files and config values are data, never code ------------------------------------------


def _calls(tree):
    import ast

    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            owner = ""
            if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name):
                owner = func.value.id
            yield node, owner, name


def test_no_code_is_loaded_or_evaluated_from_files_or_config():
    """A static scan of the library and entry points: ``torch.load`` only with
    ``weights_only=True``, ``np.load`` never with ``allow_pickle=True``, no ``eval``/``exec``,
    no ``pickle``/``yaml.load``, and Hydra's ``instantiate`` only where a controller
    config names its class (a config is trusted code there, as in any Hydra project:
    docs/controllers.md)."""
    import ast

    sources = sorted((ROOT / "sts_repro").rglob("*.py")) + sorted((ROOT / "pipelines").glob("*.py"))
    torch_loads = 0
    for path in sources:
        tree = ast.parse(path.read_text(), filename=str(path))
        where = str(path.relative_to(ROOT))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                assert not {"pickle", "dill", "cloudpickle", "marshal"} & set(names), where
        for node, owner, name in _calls(tree):
            keywords = {k.arg: k.value for k in node.keywords}
            assert name not in ("eval", "exec") or owner, f"{where}:{node.lineno} {name}()"
            assert name != "unsafe_load", f"{where}:{node.lineno}"
            if name == "instantiate":
                function = next(
                    f
                    for f in ast.walk(tree)
                    if isinstance(f, ast.FunctionDef)
                    and f.lineno <= node.lineno <= (f.end_lineno or 0)
                )
                assert (where, function.name) == (
                    "sts_repro/controllers/__init__.py",
                    "_instantiate",
                ), f"{where}:{node.lineno}"
            if owner == "yaml":
                assert name in ("safe_load", "safe_dump", "dump"), f"{where}:{node.lineno}"
            if owner == "torch" and name == "load":
                torch_loads += 1
                weights_only = keywords.get("weights_only")
                assert isinstance(weights_only, ast.Constant) and weights_only.value is True, (
                    f"{where}:{node.lineno}: torch.load without weights_only=True"
                )
            if owner == "np" and name == "load":
                pickle = keywords.get("allow_pickle")
                assert pickle is None or (
                    isinstance(pickle, ast.Constant) and pickle.value is False
                ), f"{where}:{node.lineno}: np.load with allow_pickle"
    assert torch_loads >= 2  # the policy loader and the training checkpoint
