"""No function in ``sts_repro/`` or ``pipelines/`` is longer than :data:`MAX_LINES` lines
(its decorators, signature and docstring included)."""

import ast
from pathlib import Path

from .conftest import ROOT

MAX_LINES = 80


def long_functions(root: Path, max_lines: int = MAX_LINES) -> list[str]:
    """``<path>:<line> <name> (<n> lines)`` of every function under ``root``'s
    ``sts_repro/`` and ``pipelines/`` longer than ``max_lines``."""
    found = []
    for package in ("sts_repro", "pipelines"):
        for path in sorted((root / package).rglob("*.py")):
            relative = path.relative_to(root).as_posix()
            for node in ast.walk(ast.parse(path.read_text(), filename=relative)):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                    length = node.end_lineno - first + 1
                    if length > max_lines:
                        found.append(f"{relative}:{node.lineno} {node.name} ({length} lines)")
    return found


def test_no_function_is_longer_than_the_limit():
    assert long_functions(ROOT) == []


def test_a_long_function_is_found(tmp_path):
    package = tmp_path / "sts_repro"
    package.mkdir()
    (tmp_path / "pipelines").mkdir()
    body = "".join(f"    x{i} = {i}\n" for i in range(MAX_LINES - 1))
    (package / "long.py").write_text(f"def short():\n{body}\n\n@staticmethod\ndef long():\n{body}")
    assert long_functions(tmp_path) == [f"sts_repro/long.py:{MAX_LINES + 4} long (81 lines)"]
