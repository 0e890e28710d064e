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

import ctypes
from pathlib import Path

import llvmlite.binding
import mujoco
import numba
from numba import types

_LIBRARY = Path(mujoco.__file__).parent / f"libmujoco.so.{mujoco.__version__}"
if not _LIBRARY.exists():
    raise ImportError(f"{_LIBRARY}: the mujoco package's C library was not found")


def _c_function(name: str, n_pointers: int):
    """``name`` of the library, declared for numba, or through ctypes when numba's JIT is
    off (``NUMBA_DISABLE_JIT=1``, e.g. ``make mutation``: the kernels run as Python)."""
    if numba.config.DISABLE_JIT:
        function = getattr(ctypes.CDLL(str(_LIBRARY)), name)
        function.argtypes, function.restype = [ctypes.c_size_t] * n_pointers, None
        return function
    return types.ExternalFunction(name, types.void(*[types.uintp] * n_pointers))


llvmlite.binding.load_library_permanently(str(_LIBRARY))
mj_step1 = _c_function("mj_step1", 2)
"""``mj_step1(const mjModel* m, mjData* d)``."""
mj_step2 = _c_function("mj_step2", 2)
"""``mj_step2(const mjModel* m, mjData* d)``."""
mj_fwd_position = _c_function("mj_fwdPosition", 2)
"""``mj_fwdPosition(const mjModel* m, mjData* d)``."""
mj_fwd_velocity = _c_function("mj_fwdVelocity", 2)
"""``mj_fwdVelocity(const mjModel* m, mjData* d)``."""
mj_full_m = _c_function("mj_fullM", 3)
"""``mj_fullM(const mjModel* m, const mjData* d, mjtNum* dst)``, ``dst`` an
``(nv, nv)`` C-contiguous float64 array's data pointer."""


def address(struct: mujoco.MjModel | mujoco.MjData) -> int:
    """The C address of a bindings' ``MjModel`` or ``MjData`` (its ``mjModel*``/``mjData*``)."""
    return int(struct._address)
