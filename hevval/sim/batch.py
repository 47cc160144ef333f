"""Many parameter variants of one vehicle over one cycle, in parallel.

The compiled loop releases the GIL (``nogil=True``), so a thread pool runs one
variant per core without copying the tables; each variant is a dict of
parameter-vector entries (:data:`hevval.sim.layout.PARAMS` names, SI units),
e.g. ``{"mass": 16000.0, "mu_star": 2.4}``.  Only summaries are kept (no
channel recording), which is what a parameter study needs.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

from hevval.core.errors import HevvalInputError
from hevval.sim import layout as L
from hevval.sim.cycles import Cycle, load_cycle
from hevval.sim.simulate import SimSetup, Summary, _run_compiled, _summary, setup


def run_batch(cycle: Cycle | str, variants: list[dict], vehicle=None, soc0: float = 0.6, dt: float = 0.01,
              workers: int | None = None) -> list[Summary | None]:
    """Simulate every variant; returns one :class:`Summary` per variant, in order, or None for a
    variant whose vehicle could not follow the cycle."""
    cyc = cycle if isinstance(cycle, Cycle) else load_cycle(cycle)
    base = vehicle if isinstance(vehicle, SimSetup) else setup(vehicle, soc0=soc0, dt=dt)
    for i, var in enumerate(variants):
        unknown = [k for k in var if k not in L.PARAMS]
        if unknown:
            raise HevvalInputError(None, f"variant {i}: unknown parameter(s) {unknown}")
    setups = [base.with_params(**var) for var in variants]

    def one(st: SimSetup):
        _, S = _run_compiled(st, cyc, 1, record=False, threads=True)
        if S[L.S_STATUS] != 0:
            return None
        return _summary(cyc, st, S, float(st.P[L.P_MU_STAR]))

    # compile (or load the cache) once before the threads start
    if setups:
        first = one(setups[0])
    else:
        return []
    with ThreadPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
        rest = list(pool.map(one, setups[1:]))
    return [first, *rest]
