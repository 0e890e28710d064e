"""MuJoCo's C functions, callable from numba-compiled code.

The compiled closed loop (:mod:`sts_repro.task.block`) calls ``mj_step1`` and
``mj_step2`` of the MuJoCo library the ``mujoco`` package ships, the same functions its
Python bindings call, on the ``mjModel*`` and ``mjData*`` of the bindings' structs
(:func:`address`). The library is made known to numba's linker by its file, and each
function is declared by its symbol name (``numba.types.ExternalFunction``), so that
compiled code which calls them can be cached: the symbol is resolved when the cache is
loaded, not baked in as an address. Pointers pass as ``uintp`` (the same register on
every 64-bit ABI numba supports).
"""

from __future__ import annotations

from pathlib import Path

import llvmlite.binding
import mujoco
from numba import types

_LIBRARY = Path(mujoco.__file__).parent / f"libmujoco.so.{mujoco.__version__}"
if not _LIBRARY.exists():
    raise ImportError(f"{_LIBRARY}: the mujoco package's C library was not found")
llvmlite.binding.load_library_permanently(str(_LIBRARY))

_MODEL_DATA = types.void(types.uintp, types.uintp)
mj_step1 = types.ExternalFunction("mj_step1", _MODEL_DATA)
"""``mj_step1(const mjModel* m, mjData* d)``."""
mj_step2 = types.ExternalFunction("mj_step2", _MODEL_DATA)
"""``mj_step2(const mjModel* m, mjData* d)``."""
mj_fwd_position = types.ExternalFunction("mj_fwdPosition", _MODEL_DATA)
"""``mj_fwdPosition(const mjModel* m, mjData* d)``."""
mj_fwd_velocity = types.ExternalFunction("mj_fwdVelocity", _MODEL_DATA)
"""``mj_fwdVelocity(const mjModel* m, mjData* d)``."""
mj_full_m = types.ExternalFunction("mj_fullM", types.void(types.uintp, types.uintp, types.uintp))
"""``mj_fullM(const mjModel* m, const mjData* d, mjtNum* dst)``, ``dst`` an
``(nv, nv)`` C-contiguous float64 array's data pointer."""


def address(struct: mujoco.MjModel | mujoco.MjData) -> int:
    """The C address of a bindings' ``MjModel`` or ``MjData`` (its ``mjModel*``/``mjData*``)."""
    return int(struct._address)
