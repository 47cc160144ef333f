"""The integrated powertrain-controller model: driver, hybrid control unit and plant in a
closed loop over a drive cycle (``hevval simulate``); see ``docs/simulate.md``.

numba's on-disk cache of the package is validated by :func:`hevval.sim.cache.check_jit_cache`
when :mod:`hevval.sim._jit` (which every compiled module imports) is first imported."""
