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

* The wait policy of the worker threads (spin or sleep between parallel
  regions) is chosen on import, from how busy the machine is (threads.py).
"""

from __future__ import annotations

from . import threads

# Every kernel module imports this one, so the workers' wait policy is chosen here, before the
# first parallel kernel starts numba's threads (threads.py).
threads.choose()

try:
    from numba.core.cpu_options import ParallelOptions

    PRANGE = ParallelOptions({"prange": True, "numpy": False, "comprehension": False, "reduction": False,
                              "inplace_binop": False, "setitem": False, "stencil": False, "fusion": False})
except ImportError:  # numba moved it: plain parallel=True (slower to compile, same results)
    PRANGE = True
