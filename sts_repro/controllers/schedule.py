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
    # np.clip's values, without its Python wrapper (once per agent step).
    return 1.0 + 0.5 * np.minimum(np.maximum(action, -1.0), 1.0)


def action_from_gain_scale(scale: np.ndarray) -> np.ndarray:
    """The normalized action whose gain scales are ``scale``: the inverse of
    :func:`gain_scale_from_action`,

    .. math:: u_i = 2\\,(\\mathrm{scale}_i - 1),

    e.g. the constant action that holds a constant schedule (``u = +1`` for 1.5).

    Parameters
    ----------
    scale : ``(3, 3)`` gain scales in ``[0.5, 1.5]``, rows hip, knee, ankle; columns
        ``k1, k2, K_r``.
    """
    scale = np.asarray(scale, dtype=float)
    lo, hi = GAIN_SCALE_RANGE
    if scale.shape != (3, 3) or not np.all((scale >= lo) & (scale <= hi)):
        raise ValueError(f"gain scale must be (3, 3) within [{lo}, {hi}], got {scale!r}")
    return 2.0 * (scale - 1.0)
