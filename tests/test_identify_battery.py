"""Battery models rint/rc1/rc2 and their identification (issue 11)."""

from __future__ import annotations

import numpy as np
import pytest

from hevval.core.errors import HevvalInputError
from hevval.identify.battery import BatteryRun, charge_throughput, fit_battery
from hevval.models.battery import RcBranches, foh_coefficients, rc_filter, rc_terminal_voltage
from hevval.models.params import BatteryParams

SOC = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
PACK = BatteryParams(soc=SOC, ocv=np.array([300, 320, 330, 336, 345, 360.0]),
                     r_discharge=np.array([0.20, 0.15, 0.12, 0.11, 0.10, 0.10]),
                     r_charge=np.array([0.18, 0.13, 0.11, 0.10, 0.09, 0.09]), capacity=40 * 3600.0,
                     coulombic_efficiency=1.0, soc_min=0.1, soc_max=0.9, voltage_min=1.0, voltage_max=1e3,
                     aux_power=0.0)
BRANCHES = {0: RcBranches(SOC, (), (), ()),
            1: RcBranches(SOC, (np.full(6, 0.05),), (np.full(6, 0.06),), (3.0,)),
            2: RcBranches(SOC, (np.full(6, 0.05), np.full(6, 0.04)), (np.full(6, 0.06), np.full(6, 0.05)),
                          (3.0, 60.0))}
NB = {"rint": 0, "rc1": 1, "rc2": 2}


def synthetic_run(model: str, seed: int = 3, minutes: float = 30.0, rate: float = 20.0, noise: float = 0.05,
                  soc0: float = 0.7, name: str = "synth"):
    """Random current steps (1-30 s, -80..+50 A) through the pack, voltage with white noise."""
    rng = np.random.default_rng(seed)
    n = int(minutes * 60 * rate)
    t = np.arange(n) / rate
    i = np.empty(n)
    k = 0
    while k < n:
        d = int(rng.uniform(1, 30) * rate)
        i[k:k + d] = rng.uniform(-80, 50)
        k += d
    soc = soc0 + charge_throughput(t, i, 1.0) / PACK.capacity
    v = rc_terminal_voltage(t, i, soc, PACK, BRANCHES[NB[model]]) + rng.normal(0, noise, n)
    return BatteryRun(name, t, i, v, np.round(soc, 3))  # the BMS reports SOC to 0.1 %


def true_value(e) -> float:
    par = e.name.partition("@")[0]
    if par == "capacity":
        return PACK.capacity / 3600
    if par.startswith("tau"):
        return BRANCHES[2].tau[int(par[3]) - 1]
    s = e.at
    if par == "ocv":
        return float(np.interp(s, SOC, PACK.ocv))
    if par.startswith("r0"):
        return float(np.interp(s, SOC, PACK.r_charge if par.endswith("_charge") else PACK.r_discharge))
    k = int(par[1]) - 1
    b = BRANCHES[2]
    return float(np.interp(s, SOC, (b.r_charge if par.endswith("_charge") else b.r_discharge)[k]))


# -- the models -----------------------------------------------------------------------

def test_rc_branch_is_exact_at_the_samples():
    """The first-order-hold recursion equals the closed-form response to a piecewise-linear input
    (and scipy's lsim, which integrates the same linear interpolation)."""
    from scipy.signal import lsim

    dt, tau = 0.05, 2.0
    t = np.arange(400) * dt
    u = np.where(t >= 1.0, 3.0, 0.0)  # ramps from 0 at 0.95 s to 3 at 1.0 s (linear between samples)
    v = rc_filter(u, dt, tau)
    t0 = 0.95
    # closed form: ramp response for t in [t0, t0 + dt], then the step from there
    after = t >= 1.0
    v_ramp_end = 3.0 * (1 - (tau / dt) * (1 - np.exp(-dt / tau)))
    exact = np.zeros_like(t)
    exact[after] = 3.0 + (v_ramp_end - 3.0) * np.exp(-(t[after] - (t0 + dt)) / tau)
    assert np.max(np.abs(v - exact)) < 1e-12
    rng = np.random.default_rng(0)
    w = rng.normal(0, 1, 400)
    _, ref, _ = lsim(([1.0], [tau, 1.0]), w, t, interp=True)
    assert np.max(np.abs(rc_filter(w, dt, tau) - ref)) < 1e-9
    a, b0, b1 = foh_coefficients(dt, tau)
    assert a + b0 + b1 == pytest.approx(1.0)  # unit steady-state gain


def test_rc_voltage_is_rint_plus_branches():
    run = synthetic_run("rc1", minutes=2, noise=0.0)
    from hevval.models.battery import terminal_voltage

    rint = terminal_voltage(run.current, run.soc, PACK)
    v = rc_terminal_voltage(run.t, run.current, run.soc, PACK, BRANCHES[1])
    u = np.where(run.current > 0, 0.05, 0.06) * run.current
    assert np.allclose(v - rint, rc_filter(u, 0.05, 3.0), atol=1e-12)


# -- recovery of known parameters -------------------------------------------------------

@pytest.mark.parametrize("model", ["rint", "rc1", "rc2"])
def test_recovers_known_parameters_within_intervals(model):
    run = synthetic_run(model, minutes=20 if model == "rc2" else 30)
    fit = fit_battery([run], model)
    est = [e for e in fit.identified.estimates if e.measured]
    assert len(est) >= 10
    inside = [e.lo <= true_value(e) <= e.hi for e in est]
    # 95 % intervals: most inside, none far outside (2 half-widths is 3.9 sigma)
    assert sum(inside) >= 0.85 * len(est), [(e.name, e.value, e.lo, e.hi) for e, ok in zip(est, inside) if not ok]
    for e in est:
        assert abs(e.value - true_value(e)) <= (e.hi - e.lo), e
    assert fit.identified.train_metrics["synth"].r2 > 0.999
    if model != "rint":
        assert fit.tau[0] == pytest.approx(3.0, rel=0.02)


def test_capacity_from_the_logged_soc():
    run = synthetic_run("rint")  # SOC quantised like a BMS (0.1 %)
    cap = fit_battery([run], "rint").identified.get("capacity")
    assert cap.lo <= 40.0 <= cap.hi and cap.hi - cap.lo < 1.0


def test_without_soc_only_ocv_per_ampere_hour():
    run = synthetic_run("rc1")
    run.soc = None
    with pytest.raises(HevvalInputError, match="synth.*--capacity-ah"):
        fit_battery([run], "rc1")
    fit = fit_battery([run], "rc1", capacity_ah=40.0, soc_anchor=0.7)
    assert any("only the OCV per ampere-hour" in n for n in fit.identified.notes)
    # anchored at the true start SOC, the OCV lands on the truth
    e = fit.identified.get(f"ocv@{fit.ocv_soc[1]:.3f}")
    assert e.lo <= true_value(e) <= e.hi


def test_flat_and_short_runs_are_refused_naming_the_run():
    short = synthetic_run("rint", minutes=0.5, name="short.csv")
    with pytest.raises(HevvalInputError, match="short.csv.*too short"):
        fit_battery([short], "rint")
    flat = synthetic_run("rint", name="flat.csv")
    flat.current = flat.current * 0.05  # peak 4 A: below 10 % of the 40 A 1 C rate
    with pytest.raises(HevvalInputError, match="flat.csv.*too flat.*10 %"):
        fit_battery([flat], "rint", capacity_ah=40.0)
    discharge_only = synthetic_run("rint", name="dis.csv")
    discharge_only.current = -np.abs(discharge_only.current)
    with pytest.raises(HevvalInputError, match="dis.csv.*no charging current"):
        fit_battery([discharge_only], "rint", capacity_ah=40.0)


def test_wide_interval_is_flagged():
    run = synthetic_run("rc1", noise=20.0, minutes=5)  # 20 V of noise: resistances drown in it
    fit = fit_battery([run], "rc1")
    assert fit.identified.flagged()
    assert all((e.hi - e.lo) > abs(e.value) for e in fit.identified.flagged())


def test_intervals_hold_with_correlated_residuals():
    """A slow error (AR(1), 3 s correlation) on top of white noise: OLS intervals would be several
    times too narrow; the batch-means sandwich keeps the truth inside."""
    run = synthetic_run("rc1", seed=11, noise=0.02)
    rng = np.random.default_rng(12)
    phi = np.exp(-1 / (3.0 * 20))
    w = rng.normal(0, 0.1 * np.sqrt(1 - phi ** 2), run.t.size)
    from scipy.signal import lfilter

    run.voltage = run.voltage + lfilter([1.0], [1.0, -phi], w)
    fit = fit_battery([run], "rc1")
    est = [e for e in fit.identified.estimates if e.measured and e.name != "capacity"]
    inside = [e.lo <= true_value(e) <= e.hi for e in est]
    assert sum(inside) >= 0.85 * len(est), [(e.name, e.value, e.lo, e.hi) for e, ok in zip(est, inside) if not ok]


def test_without_soc_later_runs_start_where_the_ocv_says():
    a = synthetic_run("rint", seed=4, soc0=0.7, name="a")
    b = synthetic_run("rint", seed=5, soc0=0.62, name="b")
    b.current[:40] = 0.0  # starts at rest
    b.voltage[:40] = np.interp(0.62, SOC, PACK.ocv)
    a.soc = b.soc = None
    fit = fit_battery([a, b], "rint", capacity_ah=40.0, soc_anchor=0.7)
    assert fit.soc0["a"] == 0.7
    assert fit.soc0["b"] == pytest.approx(0.62, abs=0.003)
