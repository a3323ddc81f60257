"""MuJoCo's C ``mj_step`` as a ctypes function, so that compiled loops can step the plant.

``mujoco.mj_step`` from Python costs about 1-2 us of call overhead per 1 kHz step on top
of the physics; a compiled loop calling the C function itself does not pay it. The
library is the one shipped inside the ``mujoco`` package, and ``MjModel._address`` /
``MjData._address`` are the pointers the bindings wrap. :func:`c_mj_step` returns None
where either is unavailable (another platform layout, a future binding), and the fast
loop then steps from Python instead: the same C function, the same results.
"""

from __future__ import annotations

import ctypes
import glob
import os
from functools import cache

import mujoco
import numpy as np
from numba import carray, types
from numba.extending import intrinsic

from odquad_gym.jit import kernel
from odquad_gym.layout import Field, Layout

_LIBRARY_PATTERNS = ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")


@cache
def c_mj_step():
    """ctypes ``void mj_step(const mjModel*, mjData*)``, or None."""
    folder = os.path.dirname(mujoco.__file__)
    paths = sorted(path for pattern in _LIBRARY_PATTERNS for path in glob.glob(os.path.join(folder, pattern)))
    if not paths or not hasattr(mujoco.MjModel, "_address"):
        return None
    try:
        function = ctypes.CDLL(paths[0]).mj_step
    except (OSError, AttributeError):
        return None
    function.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    function.restype = None
    return function


def addresses(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[int, int] | None:
    """The C pointers of a model and its data, or None."""
    try:
        return int(model._address), int(data._address)
    except AttributeError:
        return None


# ----------------------------------------------------------- compiled views of MjData
# A batch of loops steps N MjData from one compiled call (odquad_gym.fast.batch): each
# data's arrays are reached through their addresses, so the call needs no Python object.
# The addresses are those of the NumPy views the bindings give (fixed for the data's
# lifetime: MuJoCo allocates them once, in mj_makeData).
POINTERS = Layout("pointers", [
    Field("MODEL", doc="mjModel*"),
    Field("DATA", doc="mjData*"),
    Field("QPOS", doc="d->qpos"),
    Field("QVEL", doc="d->qvel"),
    Field("CTRL", doc="d->ctrl"),
    Field("WARNINGS", doc="&d->warning[0].number"),
    Field("SITE_XPOS", doc="d->site_xpos"),
    Field("NQ"),
    Field("NV"),
    Field("NU"),
    Field("NWARNING", doc="mjNWARNING"),
    Field("WARNING_STRIDE", doc="mjWarningStat size in ints"),
    Field("NSITE"),
])
P = POINTERS.at


def pointer_row(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray | None:
    """The :data:`POINTERS` row of one model and data, or None where the addresses are unavailable."""
    pointers = addresses(model, data)
    if pointers is None:
        return None
    warnings = data.warning.number
    row = np.zeros(POINTERS.size, dtype=np.int64)
    row[P.MODEL], row[P.DATA] = pointers
    row[P.QPOS], row[P.QVEL], row[P.CTRL] = data.qpos.ctypes.data, data.qvel.ctypes.data, data.ctrl.ctypes.data
    row[P.WARNINGS] = warnings.ctypes.data
    row[P.SITE_XPOS] = data.site_xpos.ctypes.data
    row[P.NQ], row[P.NV], row[P.NU], row[P.NSITE] = model.nq, model.nv, model.nu, model.nsite
    row[P.NWARNING] = warnings.shape[0]
    row[P.WARNING_STRIDE] = warnings.strides[0] // warnings.itemsize
    return row


def _pointer_to(element):
    """An intrinsic ``address (int64) -> element*``, for ``numba.carray``."""
    pointer = types.CPointer(element)

    @intrinsic
    def cast(typingctx, address):
        def codegen(context, builder, sig, args):
            return builder.inttoptr(args[0], context.get_value_type(pointer))

        return pointer(types.int64), codegen

    return cast


_float64_pointer = _pointer_to(types.float64)
_int32_pointer = _pointer_to(types.int32)


@kernel
def physics_views(row):
    """(qpos, qvel, ctrl, warning counts, site_xpos) of the data of one :data:`POINTERS` row,
    the same views as the bindings' ``data.qpos`` ... ``data.warning.number``, ``data.site_xpos``."""
    qpos = carray(_float64_pointer(row[P.QPOS]), row[P.NQ])
    qvel = carray(_float64_pointer(row[P.QVEL]), row[P.NV])
    ctrl = carray(_float64_pointer(row[P.CTRL]), row[P.NU])
    stride = row[P.WARNING_STRIDE]
    counts = carray(_int32_pointer(row[P.WARNINGS]), (row[P.NWARNING] - 1) * stride + 1)[::stride]
    site_xpos = carray(_float64_pointer(row[P.SITE_XPOS]), (row[P.NSITE], 3))
    return qpos, qvel, ctrl, counts, site_xpos
