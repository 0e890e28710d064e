"""Every primary config composes with the Hydra compose API; an unknown override fails clearly."""

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf.errors import ConfigAttributeError, ConfigKeyError

from .conftest import CONF_DIR

PRIMARY = sorted(p.stem for p in CONF_DIR.glob("*.yaml"))


def test_every_stage_has_a_primary_config():
    assert {"reference", "train", "evaluate", "sweep", "report", "bench"} <= set(PRIMARY)


@pytest.mark.parametrize("name", PRIMARY)
def test_primary_config_composes(name):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose(config_name=name)
    assert "paths" in cfg
    if "plant" in cfg:
        assert cfg.plant.subject.mass_kg == 75.0


@pytest.mark.parametrize("name", PRIMARY)
def test_unknown_override_fails_naming_the_key(name):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        with pytest.raises(
            (ConfigCompositionException, ConfigAttributeError, ConfigKeyError)
        ) as info:
            compose(config_name=name, overrides=["no_such_key.gain=1"])
    assert "no_such_key" in str(info.value)


def test_unknown_controller_option_is_named():
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        with pytest.raises(ConfigCompositionException) as info:
            compose(config_name="evaluate", overrides=["controller=nosuch"])
    assert "nosuch" in str(info.value)
