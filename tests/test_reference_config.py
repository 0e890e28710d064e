"""The reference stage's primary config composes, and its entry point fails cleanly."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = ROOT / "conf"


def compose_reference(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name="reference", overrides=list(overrides))


def test_reference_config_composes_with_synthetic_default():
    cfg = compose_reference()
    assert cfg.reference.source == "synthetic"
    assert (cfg.reference.duration_s, cfg.reference.rate_hz, cfg.reference.cutoff_hz) == (
        10.0,
        1000.0,
        6.0,
    )
    # The cycle starts at the plant's seated keyframe.
    assert OmegaConf.to_container(cfg.reference.synthetic.seated_deg, resolve=True) == (
        OmegaConf.to_container(cfg.plant.postures_deg.seated, resolve=True)
    )
    assert cfg.paths.reference_dir == "artifacts/reference"


def test_opensim_option_composes():
    cfg = compose_reference("reference=opensim", "reference.opensim.side=left")
    assert cfg.reference.source == "opensim" and cfg.reference.opensim.side == "left"
    assert cfg.reference.duration_s == 10.0  # shared settings come along


def test_unknown_override_fails_naming_the_key():
    with pytest.raises(ConfigCompositionException, match="reference.no_such_key"):
        compose_reference("reference.no_such_key=1")


def test_entry_point_turns_a_bad_file_into_exit_code_2(tmp_path):
    bad = tmp_path / "bad.mot"
    bad.write_text("Coordinates\ninDegrees=yes\ntime\thip_flexion_r\n0\t1\n")
    out_dir = tmp_path / "out"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipelines.reference",
            "reference=opensim",
            f"reference.opensim.path={bad}",
            f"paths.reference_dir={out_dir}",
            f"hydra.run.dir={tmp_path / 'hydra'}",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, "MUJOCO_GL": "egl"},
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert lines == [f"error: reference: {bad}: no 'endheader' line ending the header"]
    assert not out_dir.exists()
