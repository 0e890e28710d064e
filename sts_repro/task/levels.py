"""The check every uncertainty level passes: a number against its rule, and a delay in
whole physics ticks (the ``sensing``, ``actuation`` and ``human`` groups)."""

from __future__ import annotations

import math
from collections.abc import Mapping

from sts_repro.model.anthropometry import PlantConfigError


def _level(value, group: str, key: str, rule: str | None = None):
    """``value`` as a float, or ``None`` when null; refused with ``<group>.<key>=<value>
    must be ...`` against ``rule``: ``">= 0"``, ``"> 0"``, ``"in [0, 1]"``."""
    if value is None:
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise PlantConfigError(f"{group}.{key}={value!r} is not a number") from None
    ok = {
        None: math.isfinite(x),
        ">= 0": math.isfinite(x) and x >= 0.0,
        "> 0": math.isfinite(x) and x > 0.0,
        "in [0, 1]": 0.0 <= x <= 1.0,
    }[rule]
    if not ok:
        raise PlantConfigError(f"{group}.{key}={value!r} must be {rule or 'finite'}")
    return x


def _set_levels(level, group: str, rules: Mapping[str, str]) -> None:
    """Each field of the frozen ``level`` named in ``rules`` as :func:`_level` reads it
    (a float, or ``None`` for null), refused against its rule: the one place a level
    is checked, whether it comes from a config or from code."""
    for key, rule in rules.items():
        object.__setattr__(level, key, _level(getattr(level, key), group, key, rule))


def _whole_ticks(delay_ms: float, timestep_s: float, key: str) -> int:
    """``delay_ms`` as a whole number of physics ticks; refused if it is not one."""
    ticks = delay_ms * 1e-3 / timestep_s
    if abs(ticks - round(ticks)) > 1e-6:
        raise PlantConfigError(
            f"{key}={delay_ms:g} ms is not a whole number of {timestep_s * 1e3:g} ms ticks"
        )
    return round(ticks)
