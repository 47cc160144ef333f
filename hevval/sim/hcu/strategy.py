"""Pluggable energy management: the registry of strategies and the one dispatch the loop calls.

The compiled loop calls :func:`ems_step` once per step with the strategy's id
(``p.hcu.ems_strategy``), an :class:`~hevval.sim.hcu.interface.EmsInput`, the
strategy's :class:`~hevval.sim.hcu.interface.EmsState`, the parameter vector ``P``
and the :class:`~hevval.sim.hcu.interface.StrategyMaps`; it gets back an
:class:`~hevval.sim.hcu.interface.EmsOutput` (mode, engine and motor torque
targets, gear request) and the new state.  A run selects its strategy by name:
``[ems] strategy = "wl-ecms"`` in ``vehicle.toml`` or ``simulate(...,
strategy="wl-ecms")``.

Implemented: ``wl-ecms`` (:mod:`hevval.sim.hcu.wl_ecms`, eq. (30)), ``t-ecms``
(:mod:`hevval.sim.hcu.t_ecms`, eq. (29)), ``t-ecms-map`` (T-ECMS on the regulated shift map)
and ``rule`` (:mod:`hevval.sim.hcu.rule`).

Adding a strategy (the loop is not touched):

1. write ``hevval/sim/hcu/<name>.py`` with a ``@kernel`` function
   ``step(inp, st, P, maps) -> (EmsOutput, EmsState)`` that reads its parameters from the
   named record ``p = params(P)`` (:mod:`hevval.sim._records`; it may reuse
   :func:`hevval.sim.hcu.wl_ecms.threshold_mode` for the mode hysteresis and
   dwell, and :func:`hevval.sim.hcu.shift.shift_decision` for the regulated gear);
2. give it the next id in :data:`hevval.sim.hcu.registry.STRATEGIES` (plain Python, so the
   ahead-of-time path picks a strategy without numba) and a branch in :func:`ems_step`
   (``if sid == 1: return t_ecms.step(inp, st, P, maps)``; every branch returns the same
   named-tuple types);
3. new parameters: a field of the ``hcu`` record in :data:`hevval.sim.spec.PARAMETERS`
   (then ``python -m hevval.sim.spec``), read in :func:`hevval.sim.simulate._build` from
   ``vehicle.toml`` and defaulted in the reference bus's ``vehicle.toml``;
4. a test against an independent reference (a dense numpy search, say).

Every ``.py`` under ``hevval/sim`` is part of the compiled loop's fingerprint, so
the JIT and ahead-of-time caches rebuild on their own.
"""

from __future__ import annotations

from numba import njit

from hevval.sim._jit import OPTIONS
from hevval.sim._records import MuState
from hevval.sim.hcu import rule, t_ecms, wl_ecms
from hevval.sim.hcu.registry import DEFAULT, STRATEGIES, strategy_id, strategy_name  # noqa: F401


@njit(inline="always", **OPTIONS)
def ems_step(sid, inp, st, P, maps):
    """The step of strategy ``sid``: (EmsOutput, EmsState).  Inlined into the loop (numba IR),
    so the named tuples cost nothing; the strategies' own steps are separate functions, so
    a strategy a run does not use costs the loop nothing but its compile."""
    if sid == 1:
        return t_ecms.step(inp, st, P, maps)
    if sid == 2:
        return rule.step(inp, st, P, maps)
    if sid == 3:
        return t_ecms.step_regulated(inp, st, P, maps)
    return wl_ecms.step(inp, st, P, maps)


@njit(inline="always", **OPTIONS)
def equivalence_factor(ms, soc, p):
    """(mu [-], the state after: :class:`~hevval.sim._records.MuState`, the integral of the SOC
    error [s]) from the state ``ms``: eq. (31), the PI adaptation
    mu = mu* + K_p (SOC_ref - SOC) + K_i int (SOC_ref - SOC) dt when ``mu_adapt`` is set (else
    the constant mu*), within [mu_min, mu_max]; the integral runs either way."""
    soc_err = p.hcu.soc_ref - soc
    i_mu = ms.i_mu + soc_err * p.run.dt
    mu = p.hcu.mu_star
    if p.hcu.mu_adapt > 0.0:
        mu = p.hcu.mu_star + p.hcu.mu_kp * soc_err + p.hcu.mu_ki * i_mu
    return min(max(mu, p.hcu.mu_min), p.hcu.mu_max), MuState(i_mu)
