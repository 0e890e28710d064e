"""The torch thread count of a training run, chosen while it trains from the time of its own
agent steps.

Why. The loop's update is a chain of small parallel regions (128-unit layers, a few
hundred rows). On an idle 2-core machine two torch threads beat one. Beside another busy
process they are several times slower than one: while one OpenMP thread waits at a
barrier for the other, which the scheduler has parked behind the other process, nothing
of the update moves (the train stage ran 11x slower beside one single-threaded
``nice -n 19`` job). Neither count is right for every machine state, and the state
changes while a run trains, so the run measures: every :data:`PROBE_EVERY_STEPS` agent
steps that update, a short block of :data:`PROBE_STEPS` steps at the count it runs at,
then one at each other count of ``train.torch_threads``, then the rest of the period at
the count whose block was faster. A co-load that comes and goes is followed within a
period.

Two rules keep noise from deciding. The count in use is timed first, before any switch:
a block right after a switch to two threads starts their worker again, and its steps
ran slower than two threads' steady ones. And another count replaces the one in use only
when its block is faster by more than :data:`SWITCH_MARGIN`: on an idle machine one
thread's 5-step blocks came within 20 % of two threads' and, without the margin, a
five-seed ``make reproduce`` trained most of its run on one thread (one thread chosen at
every probe after the first: 35.3 ms per update against 24.6 ms at two threads fixed).
Beside a busy core the counts differ several times over, far beyond the margin.

The count changes how fast an update runs, never what it computes: the training's
policies and curves are the same bit for bit at 1 and 2 threads (tests/test_thread_governor.py
trains with the count switching every few steps against one thread throughout), so
choosing at run time keeps a run deterministic whatever the load.

Switching to one thread also releases OpenMP's idle worker (:func:`use_torch_threads`):
with ``OMP_WAIT_POLICY=ACTIVE`` (pipelines/train.py) it would otherwise keep spinning on
the other core, taking it from the other process.
"""

from __future__ import annotations

import ctypes
import statistics
import time
from collections import Counter
from collections.abc import Callable, Sequence

import torch

PROBE_EVERY_STEPS = 1000
"""Agent steps (each with its updates) from the start of one probe to the next: about 30 s
of a five-seed run. The probe of the slower count costs ``PROBE_STEPS`` slow steps per
period (about 5 % beside a busy core, where two threads ran 11x slower)."""

PROBE_STEPS = 5
"""Agent steps per count in a probe. The block's time is the median step, which ignores
up to two slow ones (the switch waking a worker thread, an episode's end with its reset
and checkpoint)."""

SWITCH_MARGIN = 0.10
"""Another count replaces the one in use when its block's median step is shorter by more
than this fraction."""

OMP_PAUSE_SOFT = 1
"""``omp_pause_soft`` of OpenMP 5.0's ``omp_pause_resource_all``."""


def use_torch_threads(n_threads: int) -> None:
    """``torch.set_num_threads(n_threads)``; at one thread also OpenMP's
    ``omp_pause_resource_all``, which ends the idle worker threads (libgomp starts them
    again at the next parallel region of more than one thread). Without an OpenMP runtime
    that has it (another build of torch), only the thread count is set."""
    torch.set_num_threads(n_threads)
    if n_threads == 1:
        pause = getattr(ctypes.CDLL(None), "omp_pause_resource_all", None)
        if pause is not None:
            pause(OMP_PAUSE_SOFT)


class ThreadGovernor:
    """Choose torch's thread count among ``counts`` from timed blocks of agent steps.

    Call :meth:`step` once after every agent step that updated. A period of
    ``every_steps`` calls starts with one block of ``probe_steps`` calls at each count
    (the count in use first, then the others in ``counts`` order), then runs at the count
    whose block had the shortest median step (the interval between calls), unless that
    is within ``margin`` of the count in use's, which is then kept. The first period
    starts at ``counts[0]``.

    Parameters
    ----------
    counts : the thread counts to choose among (``train.torch_threads``); one count: it
        is set once and never probed.
    clock : seconds, monotonic (``time.perf_counter``; a fake clock in tests).
    set_threads : applies a count (:func:`use_torch_threads`).
    every_steps, probe_steps : the period and the block length, in calls of :meth:`step`.
    margin : :data:`SWITCH_MARGIN`.
    """

    def __init__(
        self,
        counts: Sequence[int],
        clock: Callable[[], float] = time.perf_counter,
        set_threads: Callable[[int], None] = use_torch_threads,
        every_steps: int = PROBE_EVERY_STEPS,
        probe_steps: int = PROBE_STEPS,
        margin: float = SWITCH_MARGIN,
    ) -> None:
        if not counts or min(counts) < 1:
            raise ValueError(f"train.torch_threads={list(counts)}: need thread counts >= 1")
        if every_steps <= len(counts) * probe_steps or probe_steps < 3:
            raise ValueError(
                f"a period of {every_steps} steps cannot hold {len(counts)} probes "
                f"of {probe_steps} (at least 3) steps"
            )
        self.counts, self.clock, self.set_threads = tuple(counts), clock, set_threads
        self.every_steps, self.probe_steps, self.margin = every_steps, probe_steps, margin
        self.chosen = self.counts[0]
        self._order = self.counts  # the counts of the probe under way, in their order
        self.steps_at = Counter()  # thread count -> agent steps run at it
        self.choices: list[int] = []  # the count chosen by each probe
        self._calls = 0
        self._block_times: list[float] = []
        self._intervals: list[float] = []
        self._last = clock()
        self.current = self.counts[0]
        set_threads(self.current)

    def step(self) -> None:
        """Count one agent step (run at :attr:`current`); switch the count when a block or
        the probe ends."""
        now = self.clock()
        self.steps_at[self.current] += 1
        self._calls += 1
        if len(self.counts) == 1:
            return
        position = (self._calls - 1) % self.every_steps  # of the step just taken
        probing = position < len(self.counts) * self.probe_steps
        if probing:
            self._intervals.append(now - self._last)
        self._last = now
        if not probing:
            if position == self.every_steps - 1:  # the next step starts a probe
                others = [n for n in self.counts if n != self.current]
                self._order = (self.current, *others)
            return
        if position % self.probe_steps == self.probe_steps - 1:  # a block ends
            self._block_times.append(statistics.median(self._intervals))
            self._intervals = []
            block = position // self.probe_steps
            if block + 1 < len(self._order):
                self._switch(self._order[block + 1])
            else:
                self._choose()

    def _choose(self) -> None:
        """End a probe: keep the count in use (the first block's) unless another block was
        faster by more than the margin."""
        times = dict(zip(self._order, self._block_times, strict=True))
        fastest = min(self._order, key=times.__getitem__)
        kept = self._order[0]
        if times[fastest] < (1.0 - self.margin) * times[kept]:
            kept = fastest
        self.chosen = kept
        self.choices.append(kept)
        self._block_times = []
        self._switch(kept)

    def _switch(self, n_threads: int) -> None:
        if n_threads != self.current:
            self.set_threads(n_threads)
            self.current = n_threads
