"""The torch thread count of a training run, chosen while it trains from the time of its own
agent steps.

Why. The loop's update is a chain of small parallel regions (128-unit layers, a few
hundred rows). On an idle 2-core machine two torch threads beat one. Beside another busy
process they are several times slower than one: while one OpenMP thread waits at a
barrier for the other, which the scheduler has parked behind the other process, nothing
of the update moves (the train stage ran 11x slower beside one single-threaded
``nice -n 19`` job). Neither count is right for every machine state, and the state
changes while a run trains, so the run measures: every :data:`PROBE_EVERY_STEPS` agent
steps that update, a short block of :data:`PROBE_STEPS` steps at each count of
``train.torch_threads``, then the rest of the period at the count whose block was faster.
A co-load that comes and goes is followed within a period.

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
    ``every_steps`` calls starts with one block of ``probe_steps`` calls at each count (in
    ``counts`` order), then runs at the count whose block had the shortest median step
    (the interval between calls; on a tie, the earlier count).

    Parameters
    ----------
    counts : the thread counts to choose among (``train.torch_threads``); one count: it
        is set once and never probed.
    clock : seconds, monotonic (``time.perf_counter``; a fake clock in tests).
    set_threads : applies a count (:func:`use_torch_threads`).
    every_steps, probe_steps : the period and the block length, in calls of :meth:`step`.
    """

    def __init__(
        self,
        counts: Sequence[int],
        clock: Callable[[], float] = time.perf_counter,
        set_threads: Callable[[int], None] = use_torch_threads,
        every_steps: int = PROBE_EVERY_STEPS,
        probe_steps: int = PROBE_STEPS,
    ) -> None:
        if not counts or min(counts) < 1:
            raise ValueError(f"train.torch_threads={list(counts)}: need thread counts >= 1")
        if every_steps <= len(counts) * probe_steps or probe_steps < 3:
            raise ValueError(
                f"a period of {every_steps} steps cannot hold {len(counts)} probes "
                f"of {probe_steps} (at least 3) steps"
            )
        self.counts, self.clock, self.set_threads = tuple(counts), clock, set_threads
        self.every_steps, self.probe_steps = every_steps, probe_steps
        self.chosen = self.counts[0]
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
                self._switch(self.counts[0])
            return
        if position % self.probe_steps == self.probe_steps - 1:  # a block ends
            self._block_times.append(statistics.median(self._intervals))
            self._intervals = []
            block = position // self.probe_steps
            if block + 1 < len(self.counts):
                self._switch(self.counts[block + 1])
            else:
                best = min(range(len(self.counts)), key=self._block_times.__getitem__)
                self.chosen = self.counts[best]
                self.choices.append(self.chosen)
                self._block_times = []
                self._switch(self.chosen)

    def _switch(self, n_threads: int) -> None:
        if n_threads != self.current:
            self.set_threads(n_threads)
            self.current = n_threads
