"""The config schemas (sts_repro/config/): every node typed, bad keys and values named by
their full key, the agent step and the error bound in one place."""

import shutil
from dataclasses import is_dataclass

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from pipelines._stage import config_error_line
from sts_repro.config import ConfigSchemaError, check_no_unknown_keys

from .conftest import CONF_DIR, compose_config

PRIMARY = sorted(p.stem for p in CONF_DIR.glob("*.yaml"))


@pytest.mark.parametrize("name", PRIMARY)
def test_every_node_of_every_stage_config_has_a_schema(name):
    cfg = compose_config(name, "controller=pid") if name == "evaluate" else compose_config(name)
    for key in cfg:
        # train's (and tune's) `reference`: null unless train.randomize=population.
        if key == "seed" or (key == "reference" and name in ("train", "tune") and cfg[key] is None):
            continue
        nodes = cfg[key].values() if key in ("controllers", "ablation") else [cfg[key]]
        for node in nodes:
            assert is_dataclass(OmegaConf.get_type(node)), f"{name}: {key}"


@pytest.mark.parametrize(
    ("name", "override", "full_key"),
    [
        ("evaluate", "plant.subject.mass_kg=heavy", "plant.subject.mass_kg"),
        ("evaluate", "controllers.lqr.q_pos.knee=high", "controllers.lqr.q_pos.knee"),
        ("train", "train.episodes=1.5", "train.episodes"),
        ("train", "td3.deactivate_vmap=maybe", "td3.deactivate_vmap"),
        ("sweep", "disturbance.start_s=soon", "disturbance.start_s"),
        ("bench", "bench.repeats=many", "bench.repeats"),
        ("report", "report.claims.value_factor=x", "report.claims.value_factor"),
        (
            "reference",
            "reference.synthetic.timing.seat_off=x",
            "reference.synthetic.timing.seat_off",
        ),
    ],
)
def test_a_value_of_the_wrong_type_is_refused_naming_the_key(name, override, full_key):
    with pytest.raises(ConfigCompositionException) as info:
        compose_config(name, override)
    line = config_error_line(info.value)
    assert full_key in line and "\n" not in line


def test_an_unknown_key_in_a_config_file_is_named(tmp_path):
    conf = tmp_path / "conf"
    shutil.copytree(CONF_DIR, conf)
    plant = conf / "plant" / "default.yaml"
    plant.write_text(plant.read_text().replace("  height_m: 1.75", "  heigth_m: 1.75"))
    with initialize_config_dir(config_dir=str(conf), version_base=None):
        with pytest.raises(ConfigCompositionException) as info:
            compose(config_name="evaluate")
    line = config_error_line(info.value)
    assert "plant.subject.heigth_m" in line and "Key 'heigth_m' not in 'SubjectConfig'" in line


def test_a_key_appended_with_plus_is_refused_at_the_stage_entry():
    # Hydra's `+` adds a key even to a typed node; the stage entry refuses it.
    cfg = compose_config("train", "+env.reward.w_jerk=1")
    with pytest.raises(ConfigSchemaError, match=r"^env\.reward\.w_jerk: Key 'w_jerk' not in"):
        check_no_unknown_keys(cfg)
    check_no_unknown_keys(compose_config("train"))  # nothing appended, nothing refused
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        with_hydra_node = compose(config_name="sweep", return_hydra_config=True)
    check_no_unknown_keys(with_hydra_node)  # Hydra's own node is not a stage key


def test_the_agent_step_and_the_error_bound_have_one_home():
    overrides = ("episode.control_timestep_s=0.04", "episode.error_bound_deg=20")
    for name in ("evaluate", "sweep", "bench"):
        evaluation = compose_config(name, *overrides).evaluation
        assert (evaluation.control_timestep_s, evaluation.error_bound_deg) == (0.04, 20.0)
    env = compose_config("train", *overrides).env
    assert (env.control_timestep_s, env.unsafe_error_deg) == (0.04, 20.0)
    defaults = compose_config("train").env
    assert (defaults.control_timestep_s, defaults.unsafe_error_deg) == (0.02, 30.0)
