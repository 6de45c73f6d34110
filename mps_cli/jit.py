"""numba options shared by the kernels.

A first `mps run` on a machine compiles every kernel it calls (30 s at first),
so the options are chosen for compile time as well as run time (docs/performance.md):

* ``PRANGE``: the ``parallel=`` option of the parallel kernels. It
  parallelises the explicit ``prange`` loops only. ``parallel=True`` also
  turns every array expression (``np.zeros``, ``.copy()``, array arithmetic)
  into a parallel loop of its own, each compiled as one more gufunc: 0.2-0.7 s
  more per kernel, for a fill that takes microseconds. The values computed are
  the same.

  A ``ParallelOptions`` instance, not a dict: numba consumes (pops) a dict
  the first time it compiles, so a shared dict, or a second type
  specialisation, would silently fall back to ``parallel=True``.
"""

from __future__ import annotations

try:
    from numba.core.cpu_options import ParallelOptions

    PRANGE = ParallelOptions({"prange": True, "numpy": False, "comprehension": False, "reduction": False,
                              "inplace_binop": False, "setitem": False, "stencil": False, "fusion": False})
except ImportError:  # numba moved it: plain parallel=True (slower to compile, same results)
    PRANGE = True
