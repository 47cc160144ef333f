"""Index layout of the flat arrays shared by the Python side and the compiled loop.

The Python side fills and reads them by name (``P[P_MASS]``, ``S[S_E_FUEL]``); numba
treats the module-level integers as compile-time constants.  ``PARAMS`` (the float
parameter vector) comes from :mod:`hevval.sim.spec`, where each parameter belongs to a
component's record (the compiled code reads ``p.body.mass``); ``STATS`` (in-loop
accumulators: energy flows, counters, tracking error) and ``RECORD`` (the output
channels, in :mod:`hevval.core.channels` names) are the spec's name lists too; the tables
(:data:`TABLES`) are the loop's arguments after ``P``.
"""

from __future__ import annotations

from hevval.sim.spec import RECORD, STATS, TABLES, param_names

#: the flat parameter vector's names: the records of :data:`hevval.sim.spec.PARAMETERS`, one after
#: the other (their units and meaning are there)
PARAMS = param_names()

#: the engine transport delay's limits (hevval/sim/engine_delay.py): at most 1 s, and at most this
#: many steps (its ring of N + 1 slots lives on the loop's stack)
ENG_DELAY_MAX_S = 1.0
ENG_DELAY_MAX_STEPS = 4096

TABLE_NAMES = tuple(t[0] for t in TABLES)
TABLE_NDIM = tuple(t[1] for t in TABLES)


def _const(prefix: str, name: str) -> str:
    return prefix + name.upper().replace(".", "_")


__all__ = ["PARAMS", "STATS", "RECORD", "N_PARAMS", "N_STATS", "N_RECORD", "TABLES", "TABLE_NAMES", "TABLE_NDIM"]
for _i, _n in enumerate(PARAMS):
    globals()[_const("P_", _n)] = _i
    __all__.append(_const("P_", _n))
for _i, _n in enumerate(STATS):
    globals()[_const("S_", _n)] = _i
    __all__.append(_const("S_", _n))
for _i, _n in enumerate(RECORD):
    globals()[_const("R_", _n)] = _i
    __all__.append(_const("R_", _n))
N_PARAMS, N_STATS, N_RECORD = len(PARAMS), len(STATS), len(RECORD)
