"""Names of the energy-management strategies and the ids the compiled loop dispatches on.

Plain Python (no numba), so a process that runs the ahead-of-time loop can pick a
strategy without importing the JIT.  The dispatch itself is
:func:`hevval.sim.hcu.strategy.ems_step`; its docstring says how to add a strategy.
"""

from __future__ import annotations

from hevval.core.errors import HevvalInputError

#: strategy name -> the id the compiled loop dispatches on (``p.hcu.ems_strategy``)
STRATEGIES = {"wl-ecms": 0, "t-ecms": 1, "rule": 2, "t-ecms-map": 3}
DEFAULT = "wl-ecms"


def strategy_id(name: str, path=None) -> int:
    """The id of the strategy called ``name`` (case-insensitive); bad input names the choices."""
    key = str(name).strip().lower()
    if key not in STRATEGIES:
        raise HevvalInputError(path, f"unknown energy-management strategy {name!r} "
                                     f"(choose from {', '.join(sorted(STRATEGIES))})")
    return STRATEGIES[key]


def strategy_name(sid: float) -> str:
    """The name of the strategy with id ``sid``."""
    return {v: k for k, v in STRATEGIES.items()}[int(sid)]
