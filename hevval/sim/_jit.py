"""The numba options of every function on the compiled path of the step loop.

* ``fastmath``: the loop's arithmetic has no NaN or infinity to preserve;
* ``error_model="numpy"``: a division by zero gives inf instead of raising, as in numpy;
* ``_nrt=False``: no numba runtime, hence no reference counting of the arrays the
  loop is given.  It allocates nothing, so the counting is pure cost: it took 30 %
  of a cycle's run time, incremented and decremented around every helper call;
* ``cache=True``: the machine code is kept on disk; numba checks a cached function against
  its own file only, so :func:`hevval.sim.cache.check_jit_cache` runs here, before any compiled
  function of the package can load from the cache, and drops hevval's cache files when any
  source, codegen setting, version or the CPU changed (``$NUMBA_CACHE_DIR`` honoured).

``kernel`` decorates the helpers, ``component`` the components' step functions;
:func:`hevval.sim.loop.run_loop` adds ``nogil``.
"""

from __future__ import annotations

from numba import njit

from hevval.sim import cache as _cache
_cache.check_jit_cache()

OPTIONS = dict(cache=True, error_model="numpy", fastmath=True, _nrt=False)

kernel = njit(**OPTIONS)

#: a component's step function (``engine.advance``, ``battery_rc.advance``, ``amt.advance``, ...): inlined into
#: the loop at numba's IR level, so the loop's locals stay in registers across the call and the
#: tuples it returns cost nothing
component = njit(inline="always", **OPTIONS)
