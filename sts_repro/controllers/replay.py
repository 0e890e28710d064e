"""A controller that replays recorded torques: the same trajectory again, at almost no
cost (the benchmark's measure of what the closed loop itself costs)."""

from __future__ import annotations

import numba
import numpy as np


class Replay:
    """Returns the ``(K, 2, 3)`` torques of a recorded run, tick by tick: call ``i``
    after :meth:`reset` returns ``torque[i + 1]`` (tick ``i``'s torque, applied over it,
    is logged at ``i + 1``), so that a run of it on the same plant reproduces the record.

    Parameters
    ----------
    torque : ``(K, 2, 3)`` recorded torques, Nm (a rollout's ``torque``).
    name : controller name used in reports.
    """

    def __init__(self, torque: np.ndarray, name: str = "replay") -> None:
        self.name = name
        self._torque = np.ascontiguousarray(torque, dtype=float).reshape(-1, 2, 3)
        self._calls = np.zeros(1, dtype=np.int64)

    def law_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """What :func:`_replay_law` reads: ``(torques, calls)``, ``calls`` ``(1,)`` advanced
        in place (a compiled closed loop calls the law on them)."""
        return self._torque, self._calls

    def reset(self) -> None:
        """Start again from the first recorded tick."""
        self._calls[0] = 0

    def torque(self, time_s, q, qd, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        """The next recorded ``(2, 3)`` torque, Nm."""
        torque = np.empty((2, 3))
        _replay_law(*self.law_arrays(), torque)
        return torque


@numba.njit(cache=True)
def _replay_law(recorded: np.ndarray, calls: np.ndarray, torque: np.ndarray) -> None:
    """``torque = recorded[calls + 1]``, then ``calls += 1``."""
    calls[0] += 1
    torque[...] = recorded[calls[0]]
