"""The one way the package compiles a kernel: Numba's ``njit`` with the options every kernel shares.

- ``cache=True``: each kernel is compiled once per machine and source revision, then loaded
  from ``__pycache__`` (the first run's compile time is in docs/speed.md);
- ``fastmath=False``: IEEE arithmetic in source order, so each compiled twin equals its
  readable reference to 1e-12 (``tests/test_fast_loop.py``, ``tests/test_vector.py``);
- ``error_model="numpy"``: a float division by zero gives inf or nan, as in NumPy, where
  Numba's default would compile a check and a ``ZeroDivisionError`` into every division. The
  kernels' state is checked for non-finite values where it matters (the env's
  ``non_finite_state`` termination), and the checks cost compile time: with this model and one
  compiled ``run_world`` for the single and the vector env, the README's quick API ran cold
  in 15.2-16.2 s against 17.1-17.2 s before (alternated, the same box; docs/speed.md).
"""

from __future__ import annotations

from numba import njit

KERNEL_OPTIONS = {"cache": True, "fastmath": False, "error_model": "numpy"}

kernel = njit(**KERNEL_OPTIONS)  # as a decorator: @kernel
