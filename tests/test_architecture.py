"""The import contracts of pyproject.toml's import-linter section: they hold on the tree,
and they catch an import that goes up a layer or from one stage into another."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

from .conftest import ROOT

LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def lint_imports(root: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` on the packages under ``root`` with ``root/pyproject.toml``."""
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache", "--config", str(root / "pyproject.toml")],
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(root)},
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_layering_holds_on_the_tree():
    done = lint_imports(ROOT)
    assert done.returncode == 0, done.stdout[-3000:]


def copy_tree_with_import(tmp_path: Path, module: str, imported: str) -> Path:
    """The packages and pyproject.toml copied under ``tmp_path``, with ``module`` (a path
    under the root) importing ``imported``."""
    ignore = shutil.ignore_patterns("__pycache__")
    for package in ("sts_repro", "pipelines"):
        shutil.copytree(ROOT / package, tmp_path / package, ignore=ignore)
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    path = tmp_path / module
    path.write_text(path.read_text() + f"\nimport {imported}  # noqa: E402\n")
    return tmp_path


def test_an_upward_import_breaks_the_layering(tmp_path):
    done = lint_imports(copy_tree_with_import(tmp_path, "sts_repro/joints.py", "sts_repro.stages"))
    assert done.returncode != 0
    assert "sts_repro.joints is not allowed to import sts_repro.stages" in done.stdout
    assert "sts_repro.joints -> sts_repro.stages" in done.stdout


def test_a_stage_importing_another_stage_breaks_their_independence(tmp_path):
    root = copy_tree_with_import(tmp_path, "sts_repro/stages/tune.py", "sts_repro.stages.evaluate")
    done = lint_imports(root)
    assert done.returncode != 0
    assert "Independence: no stage imports another stage BROKEN" in done.stdout
    assert "sts_repro.stages.tune is not allowed to import sts_repro.stages.evaluate" in done.stdout
