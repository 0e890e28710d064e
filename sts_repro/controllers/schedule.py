"""The TD3 gain schedule: normalized actions to RBF-MFAC gain scales (paper Eqs. 27-29)."""

from __future__ import annotations

import numpy as np

GAIN_SCALE_RANGE: tuple[float, float] = (0.5, 1.5)


def gain_scale_from_action(action: np.ndarray) -> np.ndarray:
    """Map a normalized action to gain scales.

    .. math:: \\mathrm{scale}_i = 1 + 0.5\\,u_i, \\quad u_i \\in [-1, 1]

    so that ``k1 = scale_1 k01``, ``k2 = scale_2 k02``, ``K_r = scale_3 k03``. Actions
    outside ``[-1, 1]`` are clipped, keeping every gain within [0.5, 1.5] of nominal.

    Parameters
    ----------
    action : ``(3, 3)`` array, rows hip, knee, ankle; columns ``u_k1, u_k2, u_Kr``.
    """
    action = np.asarray(action, dtype=float)
    if action.shape != (3, 3):
        raise ValueError(f"gain action must be shaped (3, 3) (joint x gain), got {action.shape}")
    return 1.0 + 0.5 * np.clip(action, -1.0, 1.0)
