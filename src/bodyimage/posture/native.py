"""MuJoCo's C functions for Numba-compiled loops (the hand IK's iteration, :mod:`.dls`).

The ``mujoco`` package ships the MuJoCo library it binds (``libmujoco.so``). It is loaded into
LLVM's symbol table here and its functions declared with their C signatures as Numba external
functions, so that compiled code calls them directly, without a Python call per function, and
can be cached on disk. Pointers are passed as addresses (``uintp``): those of the
``MjModel``/``MjData`` structs (their ``_address``) and of NumPy buffers (``a.ctypes.data``).
Only ``mjtNum`` = double builds (the ``mujoco`` wheels) are supported.
"""

from __future__ import annotations

import glob
import os

import llvmlite.binding as llvm
import mujoco
from numba import types

from bodyimage.exceptions import BodyImageError


def _load_library() -> None:
    folder = os.path.dirname(mujoco.__file__)
    names = sorted(
        glob.glob(os.path.join(folder, "libmujoco.so*"))
        + glob.glob(os.path.join(folder, "libmujoco*.dylib"))
        + glob.glob(os.path.join(folder, "mujoco.dll"))
    )
    if not names or not hasattr(mujoco.MjData, "_address"):
        raise BodyImageError(
            f"The installed mujoco {mujoco.__version__} package does not expose its MuJoCo "
            f"library and struct addresses (looked for libmujoco in {folder}); the compiled "
            "hand IK needs both."
        )
    llvm.load_library_permanently(names[0])


_load_library()
_P, _INT, _NUM, _VOID = types.uintp, types.intc, types.float64, types.void


def _function(name: str, restype, *argtypes) -> types.ExternalFunction:
    return types.ExternalFunction(name, restype(*argtypes))


# mjModel*, mjData*
mj_kinematics = _function("mj_kinematics", _VOID, _P, _P)
mj_comPos = _function("mj_comPos", _VOID, _P, _P)
# (m, d, jacp, jacr, site id)
mj_jacSite = _function("mj_jacSite", _VOID, _P, _P, _P, _P, _INT)
# (res, vec, n), (res, vec1, vec2, n), ...: res and vectors are mjtNum*.
mju_addTo = _function("mju_addTo", _VOID, _P, _P, _INT)
mju_add = _function("mju_add", _VOID, _P, _P, _P, _INT)
mju_sub = _function("mju_sub", _VOID, _P, _P, _P, _INT)
mju_scl = _function("mju_scl", _VOID, _P, _P, _NUM, _INT)
mju_addToScl = _function("mju_addToScl", _VOID, _P, _P, _NUM, _INT)
mju_norm = _function("mju_norm", _NUM, _P, _INT)
# (res, mat, vec, rows, cols)
mju_mulMatVec = _function("mju_mulMatVec", _VOID, _P, _P, _P, _INT, _INT)
mju_mulMatTVec = _function("mju_mulMatTVec", _VOID, _P, _P, _P, _INT, _INT)
# (res, mat1, mat2, r1, c1, r2): res = mat1 mat2ᵀ
mju_mulMatMatT = _function("mju_mulMatMatT", _VOID, _P, _P, _P, _INT, _INT, _INT)
# (mat, n, mindiag) -> rank; (res, mat, vec, n)
mju_cholFactor = _function("mju_cholFactor", _INT, _P, _INT, _NUM)
mju_cholSolve = _function("mju_cholSolve", _VOID, _P, _P, _P, _INT)
# (quat, mat), (res, qa, qb)
mju_mat2Quat = _function("mju_mat2Quat", _VOID, _P, _P)
mju_subQuat = _function("mju_subQuat", _VOID, _P, _P, _P)
