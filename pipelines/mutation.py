"""`make mutation`: mutmut 3 on the decision code, one run per target, and a summary.

Each target (:data:`TARGETS`) is a group of source files, the mutants that count in them
(mutmut's mangled function names, globbed; optionally only the lines that match a
pattern) and the test files that cover them. For each target the tree is copied to
``artifacts/mutation/<target>/`` with ``[tool.mutmut]`` of ``pyproject.toml`` narrowed to
the target (``only_mutate``, ``pytest_add_cli_args_test_selection``,
``do_not_mutate_patterns``), and ``mutmut run --max-children <cores>`` runs there under
``nice -n 10``; mutmut copies that tree once more into its own ``mutants/``. The per-tick
control laws are numba kernels, which mutmut does not mutate (it skips decorated
functions): their target's copy has the ``@numba.njit`` lines removed and runs with
``NUMBA_DISABLE_JIT=1``, so the kernels run as the plain Python they are written in.

A target with a ``sample`` runs that many of its mutants, drawn with a fixed seed
(:data:`SAMPLE_SEED`) from all it has, so that the whole run fits 30 min on two cores:
the mutants are generated first (mutmut's own generation, :func:`generate_mutants`), the
draw is written to ``artifacts/mutation/<target>/sample.json``, and mutmut runs those by
name. Its score is then an estimate of the whole target's, given with its 95 % Wilson
interval.

``artifacts/mutation/summary.md`` has, per source file, the mutants, killed, survived,
timeouts, the ones judged equivalent in ``tests/mutation_equivalent.txt`` (one mutant
name and a one-line reason per line) and the score ``(killed + timeout) / (mutants -
equivalent)``; then every surviving mutant with its diff. ``make mutation ARGS="claims"``
runs one target.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import json
import os
import random
import re
import shutil
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass, field, replace
from fnmatch import fnmatch
from pathlib import Path

from scipy.stats import binomtest
from tqdm import tqdm

from sts_repro.artifacts import write_text

ROOT = Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "artifacts" / "mutation"
EQUIVALENT_FILE = ROOT / "tests" / "mutation_equivalent.txt"
COPIED = ("sts_repro", "pipelines", "tests", "conf")
TARGET_SCORE = 0.9
SAMPLE_SEED = 2026
"""The seed of every sampled target's draw: the same mutants on every run of one tree."""


@dataclass(frozen=True)
class Target:
    """One mutmut run: the files mutated, which of their mutants count, the tests run.

    ``functions`` are globs of mutmut's mangled names within a file (``x_name`` for a
    function, ``xǁClassǁmethod`` for a method); ``lines`` a regular expression: when set,
    only lines that match it are mutated; ``skip``: lines that match it are not mutated;
    ``sample``: run this many of the counted mutants, drawn with :data:`SAMPLE_SEED`
    (``None``: all); ``plain_python`` removes ``@numba.njit``; ``isolation`` is mutmut's
    ``process_isolation`` (``forkserver`` where the tests use torch, which a plain fork
    of the stats process can deadlock).
    """

    name: str
    sources: tuple[str, ...]
    tests: tuple[str, ...]
    functions: tuple[str, ...] = ("*",)
    lines: str | None = None
    skip: str | None = None
    sample: int | None = None
    plain_python: bool = False
    isolation: str = "fork"
    pytest_args: tuple[str, ...] = field(default_factory=tuple)


# The claim tests (not the report's build).
_CLAIM_TESTS = "claim or verdict or tolerance or c2_ or benchmark or robustness or reproduced"

TARGETS: tuple[Target, ...] = (
    Target(
        "metrics",
        ("sts_repro/evaluation/metrics.py",),
        (
            "tests/test_metrics.py",
            "tests/test_metrics_rows.py",
            "tests/test_seed_statistics.py",
            "tests/test_properties.py",
            "tests/test_report.py",
            "-k",
            "metric or offset or seed or table9",
        ),
    ),
    Target(
        "disturbance",
        (
            "sts_repro/task/disturbance.py",
            "sts_repro/task/closed_loop.py",
            "sts_repro/task/tick.py",
        ),
        # The window case by case; the property test (test_properties.py) draws 25
        # windows on the plant, too slow to run for every mutant.
        ("tests/test_disturbance_window.py",),
        functions=(
            "xǁDisturbanceǁ*",
            "xǁClosedLoopǁ__init__",
            "xǁClosedLoopǁ_tick_arrays",
            "x__tick_tail",
        ),
        plain_python=True,  # the loop's disturbance lines are in a numba kernel
        # The window: the Disturbance type and the lines of the loop that apply it.
        lines=r"disturbance|on_tick|off_tick|dofs|magnitude|start_s|duration_s|sides|SIDES|joint",
    ),
    Target(
        "schedule",
        ("sts_repro/controllers/schedule.py",),
        ("tests/test_properties.py", "tests/test_controllers.py", "-k", "gain_scale"),
    ),
    Target(
        "reproduce",
        ("pipelines/reproduce.py",),
        # Not the test that runs a stage's process (47 s traced, for each mutant of main).
        (
            "tests/test_reproduce.py",
            "tests/test_reproduce_skip.py",
            "-k",
            "not test_a_stage_with_its_stamp_and_outputs_is_skipped",
        ),
    ),
    Target(
        "checkpoint",
        ("sts_repro/rl/checkpoint.py",),
        # The unit tests; tests/test_rl_training.py trains TD3 for every mutant.
        ("tests/test_checkpoint.py",),
        isolation="forkserver",
    ),
    Target(
        "claims",
        ("sts_repro/report/claims.py",),
        # The claim tests of test_report.py; the property tests of the verdicts
        # (test_properties.py) draw hundreds of reports, too slow for every mutant.
        (
            "tests/test_report.py",
            "tests/test_claims.py",
            "tests/test_claims_evidence.py",
            "-k",
            _CLAIM_TESTS,
        ),
        # The rules and tolerances, not the report's wording: the lines that build the
        # evidence text (f-strings, string continuations) and the verdicts table are
        # left alone (test_claims_evidence.py checks the sentences on planted data).
        functions=(
            "xǁToleranceǁ*",
            "x__claim",
            "x__verdict",
            "x__match",
            "x__missing_rows",
            "x_claim_*",
            "x_evaluate_claims",
            "x__pct",
            "x__ladder_parts",
            "x_learning_beyond_constant",
            "x_rmse_growth_per_nm",
            "x_paper_rmse_growth_per_nm",
            "x_paper_hip_rms_spread",
        ),
        skip=r"""\bf"|^\s*"|parts\.append\(""",
    ),
    Target(
        "control_laws",
        (
            "sts_repro/controllers/pid.py",
            "sts_repro/controllers/lqr.py",
            "sts_repro/controllers/smc.py",
            "sts_repro/controllers/rbf_mfac.py",
        ),
        # The direct transcriptions of each law and the per-tick cases (anti-windup,
        # saturation, the gain scale); the closed-loop toy-plant runs are too slow in
        # plain Python for every mutant.
        (
            "tests/test_controllers.py",
            "tests/test_control_law_kernels.py",
            "-k",
            "transcription or anti_windup or integrator or equivalent_control or gain_scale "
            "or kernel",
        ),
        functions=("x__*_law",),
        plain_python=True,
    ),
)

# The targets of the plant, the references, the study and the report's formulas: each
# with the tests that check it against something independent (a hand computation, a
# published formula, a physical invariant, planted data).
TARGETS += (
    Target(
        "anthropometry",
        (
            "sts_repro/model/anthropometry.py",
            "sts_repro/model/bodies.py",
            "sts_repro/model/population.py",
        ),
        # The soles' test: the feet's geoms place the support polygon.
        (
            "tests/test_anthropometry_inertia.py",
            "tests/test_physics_invariants.py::test_the_soles_by_hand",
        ),
        # The bodies' inertials only (their geometry is the plant tests'): the functions
        # that place a segment's mass and inertia, less their geoms' drawing attributes.
        functions=(
            "x_human_segments",
            "x__positive",
            "x_forearm_and_hand",
            "x_hat_parts",
            "x_upper_body",
            "x__segment_inertial",
            "x__foot",
            "xǁSubjectǁplant_overrides",
            "x__check",
            "x_sample_population",
            "x_perturb_segments",
        ),
        skip=r"rgba=|contype=|conaffinity=|size=\[|name=f|type=\"|mass=0,",
    ),
    Target("ground", ("sts_repro/ground.py",), ("tests/test_physics_invariants.py",)),
    Target(
        "rollout",
        ("sts_repro/evaluation/rollout.py",),
        ("tests/test_rollout_record.py", "tests/test_estimator.py", "-m", "not slow"),
        # The record and its replay; the replay's centre of pressure is ground's target.
        functions=(
            "xǁEstimateRecordǁ*",
            "x_estimate_record",
            "xǁRolloutǁ*",
            "x_simulate",
            "x_replay_inputs",
        ),
    ),
    Target(
        "env_reward",
        ("sts_repro/rl/env.py",),
        ("tests/test_env_reward.py",),
        # Eq. 25's observation and Eq. 30's reward; the episode loop is test_rl_env.py's.
        functions=(
            "x_tracking_signals",
            "x__observation_from",
            "x__reward_from",
            "x_reward_terms",
            "x_agent_observation",
            "x_agent_reward",
        ),
        isolation="forkserver",
    ),
    Target(
        "closed_loop_models",
        (
            "sts_repro/task/sensing.py",
            "sts_repro/task/actuation.py",
            "sts_repro/task/human.py",
            "sts_repro/task/levels.py",
            "sts_repro/task/tick.py",
        ),
        # The models tick by tick and whole ticks; the divergence runs are the target
        # below's, and so are the divergence check's lines.
        ("tests/test_closed_loop_models.py", "-k", "not diverge"),
        skip=r"DIVERGENCE_CHECK_TICKS|bad_qacc|bound",
        plain_python=True,
    ),
    Target(
        "divergence",
        ("sts_repro/task/closed_loop.py", "sts_repro/task/tick.py"),
        ("tests/test_closed_loop_models.py", "-k", "diverge"),
        functions=("xǁClosedLoopǁrun", "x__tick_head"),
        # The check (a numba kernel): its period, its bound and where it stops the run.
        lines=r"DIVERGENCE_CHECK_TICKS|bad_qacc|bound|return False|diverged|reached",
        plain_python=True,
    ),
    Target(
        "reference",
        (
            "sts_repro/reference/processing.py",
            "sts_repro/reference/phases.py",
            "sts_repro/reference/opensim.py",
        ),
        (
            "tests/test_reference_signals.py",
            "tests/test_reference_opensim.py",
            "tests/test_opensim_reader.py",
        ),
        # The numbers and the rules, not the wording of the errors (the bad-input tests
        # match their messages): a line that only builds a message is left alone.
        skip=r"""ReferenceDataError\(f?"|^\s*f?"[^"]*"\)?$""",
    ),
    Target(
        "uncertainty",
        ("sts_repro/report/uncertainty.py", "sts_repro/stages/uncertainty.py"),
        ("tests/test_verdict_boundaries.py",),
        # The verdict and the metrics it uses; the tables' and figures' drawing and the
        # stage's cells and overrides are the study tests' (tests/test_uncertainty_study.py).
        functions=(
            "x_with_failure",
            "x_prepare_results",
            "x_level_summary",
            "x__ladder",
            "x_failure_magnitudes",
            "x_beats",
            "x_axis_verdicts",
            "x_torque_step_nm",
        ),
    ),
    Target(
        "report_formulas",
        (
            "sts_repro/report/stiffness.py",
            "sts_repro/report/torque_floor.py",
            "sts_repro/report/estimator.py",
        ),
        ("tests/test_report_formulas.py", "tests/test_estimator.py", "-m", "not slow"),
        # The formulas and the tables they fill, not the estimator's figure.
        functions=(
            "x_implied_stiffness",
            "x_stiffness_table",
            "x_stiffness_markdown",
            "xǁTorqueFloorǁrows",
            "x_required_torque",
            "x_torque_floor",
            "x_after_seat_off",
            "x_estimator_metrics",
            "x_estimator_table",
            "x_estimator_lines",
        ),
        # The numbers, not the wording: the lines that are only text (the table's header,
        # the note, the sentences' f-strings) are left alone.
        skip=r"""^\s*\+?\s*f?"[^"]*"?,?$|^\s*\+ f"|^\s*f"|^\s*"[^"]*"$""",
    ),
)

# The targets sampled to fit `make mutation` in 30 min on two cores (the whole run of
# every mutant of them took about 3,000 mutants of a few seconds each): the number of
# their mutants that runs, drawn with SAMPLE_SEED. The other targets run all.
SAMPLE_SIZES = {
    "anthropometry": 150,
    "ground": 120,
    "rollout": 100,
    "env_reward": 100,
    "closed_loop_models": 120,
    "reference": 150,
    "uncertainty": 120,
    "report_formulas": 120,
}
TARGETS = tuple(replace(t, sample=SAMPLE_SIZES.get(t.name)) for t in TARGETS)

NJIT_LINE = re.compile(r"^\s*@numba\.njit\b.*\n", re.MULTILINE)
SECTION = re.compile(r"^\[tool\.mutmut\]\n(?:(?!\[).*\n)*", re.MULTILINE)


def _module_of(source: str) -> str:
    return source.removesuffix(".py").replace("/", ".")


def _counts(mutant: str, target: Target) -> bool:
    """Whether ``mutant`` (``module.mangled__mutmut_N``) is one of the target's."""
    mangled = mutant.partition("__mutmut_")[0].rpartition(".")[2]
    return any(fnmatch(mangled, pattern) for pattern in target.functions)


def _mutmut_section(target: Target) -> str:
    base = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]
    config = {
        **base,
        "only_mutate": list(target.sources),
        "pytest_add_cli_args_test_selection": list(target.tests),
        "pytest_add_cli_args": [*base.get("pytest_add_cli_args", []), *target.pytest_args],
        "process_isolation": target.isolation,
    }
    patterns = []
    if target.lines:
        # mutmut skips lines that match a pattern: every line that does not match ours.
        patterns.append(f"^(?!.*({target.lines}))")
    if target.skip:
        patterns.append(target.skip)
    if patterns:
        config["do_not_mutate_patterns"] = patterns
    body = "".join(f"{key} = {json.dumps(value)}\n" for key, value in config.items())
    return "[tool.mutmut]\n" + body


def prepare(target: Target) -> Path:
    """A fresh copy of the tree for ``target`` with its ``[tool.mutmut]``."""
    work = OUT_DIR / target.name
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", ".hypothesis", "*.pyc")
    for name in COPIED:
        shutil.copytree(ROOT / name, work / name, ignore=ignore)
    pyproject = (ROOT / "pyproject.toml").read_text()
    if not SECTION.search(pyproject):
        raise SystemExit("error: mutation: pyproject.toml has no [tool.mutmut] section")
    (work / "pyproject.toml").write_text(SECTION.sub(lambda _: _mutmut_section(target), pyproject))
    if target.plain_python:
        for source in target.sources:
            path = work / source
            path.write_text(NJIT_LINE.sub("", path.read_text()))
    return work


def _environment(target: Target) -> dict[str, str]:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    # One thread per mutant: a BLAS or OpenMP pool started in the stats process can hang
    # in a forked child (seen as timeouts of the plant's tests).
    env.update(
        {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    )
    if target.plain_python:
        env["NUMBA_DISABLE_JIT"] = "1"
    return env


# mutmut's own generation step (the first part of `mutmut run`), without running a test.
_GENERATE = """
import os, sys
import mutmut.__main__ as m
m.set_mutant_under_test("mutant_generation")
os.makedirs("mutants", exist_ok=True)
m.copy_src_dir(); m.copy_also_copy_files(); m.setup_source_paths()
m.store_lines_covered_by_tests()
m.create_mutants(int(sys.argv[1]))
"""


def generate_mutants(target: Target, work: Path, children: str) -> list[str]:
    """Generate the mutants of ``target`` in ``work`` (mutmut's generation step: the later
    ``mutmut run`` finds them unchanged) and return the names of those that count."""
    code = subprocess.call(
        [sys.executable, "-c", _GENERATE, children],
        cwd=work,
        env=_environment(target),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    if code != 0:
        raise SystemExit(f"error: mutation: generating the mutants of {target.name} failed")
    names = []
    for source in target.sources:
        meta = json.loads((work / "mutants" / f"{source}.meta").read_text())
        names += [name for name in meta["exit_code_by_key"] if _counts(name, target)]
    return sorted(names)


def draw_sample(names: list[str], size: int) -> list[str]:
    """``size`` of ``names`` drawn with :data:`SAMPLE_SEED` (all of them when fewer)."""
    if size >= len(names):
        return list(names)
    return sorted(random.Random(SAMPLE_SEED).sample(sorted(names), size))


def run_target(target: Target, children: int | None = None) -> float:
    """Run mutmut on ``target`` with ``children`` mutants at a time (default: one per
    core); returns the wall time in seconds."""
    started = time.perf_counter()
    work = prepare(target)
    children = str(children or os.cpu_count() or 1)
    names = [f"{_module_of(s)}.{f}__mutmut_*" for s in target.sources for f in target.functions]
    if target.sample is not None:
        drawn = draw_sample(generate_mutants(target, work, children), target.sample)
        write_text(work / "sample.json", json.dumps(drawn, indent=1) + "\n")
        names = drawn
    mutmut = str(Path(sys.executable).with_name("mutmut"))
    # One mutant per core: each child runs its few test files in one process.
    command = ["nice", "-n", "10", mutmut, "run", "--max-children", children, *names]
    with open(work / "mutmut.log", "w") as log:
        code = subprocess.call(
            command, cwd=work, env=_environment(target), stdout=log, stderr=subprocess.STDOUT
        )
    wall_s = time.perf_counter() - started
    if code != 0:
        raise SystemExit(
            f"error: mutation: mutmut failed on target {target.name} (exit {code}); "
            f"see {(work / 'mutmut.log').relative_to(ROOT)}"
        )
    tqdm.write(f"[mutation] {target.name}: {wall_s:.0f} s")
    return wall_s


# mutmut's exit codes (mutmut/stats.py) grouped as the summary counts them.
KILLED = {1, 3, 37}
TIMEOUT = {36, -24, 24, 152, 255}
SURVIVED = {0, 5, 33}


def read_equivalent() -> dict[str, str]:
    """``tests/mutation_equivalent.txt``: ``<mutant name> <reason>`` per line, ``#`` comments.

    A name ``<target>:<mutant name>`` holds for that target only: targets that mutate the
    same file with different line filters give the same name to different mutants."""
    equivalent = {}
    if not EQUIVALENT_FILE.exists():
        return equivalent
    for number, line in enumerate(EQUIVALENT_FILE.read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        name, _, reason = line.partition(" ")
        if not reason.strip():
            raise SystemExit(f"error: {EQUIVALENT_FILE.name}:{number}: {name} has no reason")
        equivalent[name] = reason.strip()
    return equivalent


def results(target: Target) -> tuple[dict[str, dict[str, int]], int | None]:
    """Exit code of every mutant run, per source file, from mutmut's ``.meta`` files, and
    for a sampled target the number of mutants it was drawn from."""
    work = OUT_DIR / target.name
    sample_file = work / "sample.json"
    drawn = set(json.loads(sample_file.read_text())) if sample_file.exists() else None
    by_source, total = {}, 0
    for source in target.sources:
        meta = json.loads((work / "mutants" / f"{source}.meta").read_text())
        counted = {n: c for n, c in meta["exit_code_by_key"].items() if _counts(n, target)}
        total += len(counted)
        by_source[source] = {n: c for n, c in counted.items() if drawn is None or n in drawn}
    return by_source, None if drawn is None else total


def _function_sources(path: Path) -> dict[str, str]:
    """Source of every function in mutmut's mutated copy of a file, by name."""
    text = path.read_text()
    lines = text.splitlines()
    return {
        node.name: "\n".join(lines[node.lineno - 1 : node.end_lineno])
        for node in ast.walk(ast.parse(text))
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
    }


def _diff(functions: dict[str, str], mutant: str) -> str:
    """The lines a mutant changes: its function against the original (``-`` / ``+``)."""
    qualified = mutant.rpartition(".")[2]
    orig_name = qualified.partition("__mutmut_")[0] + "__mutmut_orig"
    original = functions.get(orig_name, "")
    mutated = functions.get(qualified, "").replace(qualified, orig_name, 1)
    lines = difflib.unified_diff(original.splitlines(), mutated.splitlines(), n=0, lineterm="")
    return "\n".join(line for line in lines if line[:1] in "+-" and line[:3] not in ("+++", "---"))


@dataclass
class Tally:
    """The mutants of one file or target by outcome; ``drawn_from``: the mutants a sample
    was drawn from (``None``: all were run)."""

    run: int = 0
    killed: int = 0
    timeout: int = 0
    survived: int = 0
    equivalent: int = 0
    drawn_from: int | None = None

    def add(self, codes: dict[str, int], equivalent: dict[str, str]) -> list[str]:
        """Count ``codes`` (mutant name -> exit code); returns the survivors' names."""
        alive = sorted(name for name, code in codes.items() if code in SURVIVED)
        self.run += len(codes)
        self.killed += sum(code in KILLED for code in codes.values())
        self.timeout += sum(code in TIMEOUT for code in codes.values())
        self.survived += len(alive)
        self.equivalent += sum(name in equivalent for name in alive)
        return alive

    @property
    def other(self) -> int:
        return self.run - self.killed - self.timeout - self.survived

    @property
    def score(self) -> float:
        denominator = self.run - self.equivalent
        return (self.killed + self.timeout) / denominator if denominator else float("nan")

    def interval(self) -> str:
        """The score's 95 % Wilson interval when the mutants are a sample, else ``all``."""
        denominator = self.run - self.equivalent
        if self.drawn_from is None or not denominator:
            return "all run"
        ci = binomtest(self.killed + self.timeout, denominator).proportion_ci(method="wilson")
        return f"{100 * ci.low:.1f}-{100 * ci.high:.1f} %"

    def cells(self) -> str:
        run = str(self.run) if self.drawn_from is None else f"{self.run} of {self.drawn_from}"
        return (
            f"{run} | {self.killed} | {self.survived} | {self.timeout} | {self.other} | "
            f"{self.equivalent} | {100 * self.score:.1f} % | "
            f"{'yes' if self.score >= TARGET_SCORE else 'NO'}"
        )


def equivalent_for(target: Target, equivalent: dict[str, str]) -> dict[str, str]:
    """The equivalent mutants of ``target``: the unqualified names and its own."""
    prefix = f"{target.name}:"
    own = {
        name.removeprefix(prefix): r for name, r in equivalent.items() if name.startswith(prefix)
    }
    return {**{n: r for n, r in equivalent.items() if ":" not in n}, **own}


def summary(targets: tuple[Target, ...], walls: dict[str, float]) -> str:
    every_equivalent = read_equivalent()
    target_rows, file_rows, survivors = [], [], []
    for target in targets:
        equivalent = equivalent_for(target, every_equivalent)
        by_source, drawn_from = results(target)
        whole = Tally(drawn_from=drawn_from)
        for source, codes in by_source.items():
            tally = Tally()
            alive = tally.add(codes, equivalent)
            whole.add(codes, equivalent)
            file_rows.append(f"| {target.name} | `{source}` | {tally.cells()} |")
            functions = _function_sources(OUT_DIR / target.name / "mutants" / source)
            for name in alive:
                survivors.append((_diff(functions, name), name, equivalent.get(name)))
        target_rows.append(
            f"| {target.name} | {whole.cells()} | {whole.interval()} | "
            f"{walls.get(target.name, 0.0):.0f} |"
        )
    header = (
        "| mutants | killed | survived | timeout | other | equivalent | score "
        f"| >= {100 * TARGET_SCORE:.0f} % |"
    )
    lines = [
        "# Mutation testing (mutmut 3)",
        "",
        "Score = (killed + timeout) / (mutants - equivalent); survived counts mutants no",
        "selected test reached (mutmut's `no tests`) too; `other` are mutants mutmut could",
        "not check (suspicious, segfault, not checked). Equivalent mutants and their reasons:",
        "`tests/mutation_equivalent.txt`. A target whose mutants read `n of N` ran a sample",
        f"of n drawn with seed {SAMPLE_SEED} (`pipelines/mutation.py`, `Target.sample`); its",
        "score estimates the whole target's, with its 95 % Wilson interval.",
        "",
        f"| target {header} 95 % interval | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        *target_rows,
        "",
        f"Total wall time {sum(walls.values()):.0f} s (`nice -n 10`, `--max-children` = the "
        "cores), generating the mutants and mutmut's own test runs included.",
        "",
        "## Per file",
        "",
        f"| target | file {header}",
        "|---|---|---|---|---|---|---|---|---|---|",
        *file_rows,
        "",
        "## Surviving mutants",
        "",
    ]
    if not survivors:
        lines.append("None.")
    for diff, name, reason in survivors:
        status = f"equivalent: {reason}" if reason else "**not equivalent: needs a test**"
        lines += [f"- `{name}` ({status})", "", "```diff", diff, "```", ""]
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="make mutation", description=__doc__.splitlines()[0])
    parser.add_argument("targets", nargs="*", help="targets to run (default: all)")
    parser.add_argument(
        "--summary-only", action="store_true", help="rewrite summary.md from the last runs"
    )
    parser.add_argument(
        "--max-children", type=int, default=None, help="mutants at a time (default: the cores)"
    )
    args = parser.parse_args(argv)
    known = {t.name: t for t in TARGETS}
    unknown = [name for name in args.targets if name not in known]
    if unknown:
        print(f"error: mutation: unknown target {unknown[0]!r}; expected one of {', '.join(known)}")
        return 2
    targets = tuple(known[name] for name in args.targets) if args.targets else TARGETS
    walls_path = OUT_DIR / "wall_times.json"
    walls = json.loads(walls_path.read_text()) if walls_path.exists() else {}
    if not args.summary_only:
        started = time.perf_counter()
        # A bar over the targets (disable=None: none when stdout is not a terminal).
        for target in tqdm(targets, desc="mutation", unit="target", disable=None):
            walls[target.name] = run_target(target, args.max_children)
            write_text(walls_path, json.dumps(walls, indent=2) + "\n")
        print(f"[mutation] wall time {time.perf_counter() - started:.0f} s", flush=True)
    done = tuple(t for t in TARGETS if (OUT_DIR / t.name / "mutants").exists())
    write_text(
        OUT_DIR / "summary.md", summary(done, {t.name: walls.get(t.name, 0.0) for t in done})
    )
    print(f"[mutation] {(OUT_DIR / 'summary.md').relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
