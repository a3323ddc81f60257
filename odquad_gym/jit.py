"""The one way the package compiles a kernel: Numba's ``njit`` with the options every kernel shares.

- ``cache=True``: each kernel is compiled once per machine and source revision, then loaded
  from ``__pycache__`` (the first run's compile time is in docs/speed.md);
- ``fastmath=False``: IEEE arithmetic in source order, so each compiled twin equals its
  readable reference to 1e-12 (``tests/test_fast_loop.py``, ``tests/test_vector.py``);
- ``error_model="numpy"``: a float division by zero gives inf or nan, as in NumPy, where
  Numba's default would compile a check and a ``ZeroDivisionError`` into every division. The
  kernels' state is checked for non-finite values where it matters (the env's
  ``non_finite_state`` termination), and the checks cost compile time (the first run's compile,
  measured against the revision before: docs/speed.md).
"""

from __future__ import annotations

from numba import njit

KERNEL_OPTIONS = {"cache": True, "fastmath": False, "error_model": "numpy"}

kernel = njit(**KERNEL_OPTIONS)  # as a decorator: @kernel
