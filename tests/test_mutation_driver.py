"""The mutation driver's sampling and score (pipelines/mutation.py), on planted outcomes."""

from __future__ import annotations

import pytest
from scipy.stats import binomtest

from pipelines.mutation import KILLED, SURVIVED, TIMEOUT, Tally, draw_sample

NAMES = [f"pkg.mod.x_f__mutmut_{k}" for k in range(1, 101)]


def test_a_sample_is_fixed_by_its_seed_and_drawn_from_the_names() -> None:
    first, second = draw_sample(NAMES, 30), draw_sample(list(reversed(NAMES)), 30)
    assert first == second  # the order the names come in does not change the draw
    assert len(set(first)) == 30 and set(first) <= set(NAMES)
    assert first != NAMES[:30]  # a draw, not the first 30
    assert draw_sample(NAMES, 500) == NAMES


def test_the_score_counts_timeouts_as_killed_and_leaves_out_the_equivalents() -> None:
    killed, timeout, survived = sorted(KILLED)[0], sorted(TIMEOUT)[0], sorted(SURVIVED)[0]
    codes = {f"m{k}": killed for k in range(16)}
    codes |= {"t1": timeout, "t2": timeout, "s1": survived, "s2": survived}
    tally = Tally()
    alive = tally.add(codes, {"s2": "a reason"})
    assert alive == ["s1", "s2"]
    assert (tally.run, tally.killed, tally.timeout, tally.survived) == (20, 16, 2, 2)
    assert tally.score == pytest.approx(18 / 19)  # (16 + 2) / (20 - 1)
    assert tally.interval() == "all run"
    assert tally.cells().endswith("| 94.7 % | yes")


def test_a_sampled_score_carries_its_wilson_interval_and_fails_below_ninety() -> None:
    killed, survived = sorted(KILLED)[0], sorted(SURVIVED)[0]
    codes = {f"m{k}": killed if k < 44 else survived for k in range(50)}
    tally = Tally(drawn_from=400)
    tally.add(codes, {})
    expected = binomtest(44, 50).proportion_ci(method="wilson")
    assert tally.interval() == f"{100 * expected.low:.1f}-{100 * expected.high:.1f} %"
    assert tally.cells().startswith("50 of 400 |")
    assert tally.cells().endswith("| 88.0 % | NO")


def test_an_equivalent_named_for_a_target_holds_for_that_target_only() -> None:
    from pipelines.mutation import TARGETS, equivalent_for

    divergence = next(t for t in TARGETS if t.name == "divergence")
    models = next(t for t in TARGETS if t.name == "closed_loop_models")
    listed = {"m.x_f__mutmut_1": "any", "divergence:m.x_g__mutmut_12": "its own"}
    assert equivalent_for(divergence, listed) == {
        "m.x_f__mutmut_1": "any",
        "m.x_g__mutmut_12": "its own",
    }
    assert equivalent_for(models, listed) == {"m.x_f__mutmut_1": "any"}
