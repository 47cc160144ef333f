"""The integrated powertrain-controller model: driver, hybrid control unit and plant in a
closed loop over a drive cycle (``hevval simulate``); see ``docs/simulate.md``."""

from hevval.sim import _jitcache

_jitcache.check()  # before any compiled function of the package loads its on-disk cache
