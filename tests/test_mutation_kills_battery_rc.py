"""Tests that kill the mutants cosmic-ray left alive in hevval/sim/battery_rc.py (issue 12 item 6;
docs/testing.md, "Numba components").

References, none of them the implementation's own numbers: the closed form of an RC branch under
a held current, the conservation of the terminal power (U I = demand), coulomb counting with the
coulombic efficiency (eq. (11)), the matched-load maximum e^2 / 4R of a source behind a resistance,
the closed form of the hysteresis ODE, and the emulated bench's convention
(:func:`hevval.emulate.battery.simulate_rc`: a branch takes its discharge resistance unless the
power charges).  Packs with one branch, two branches or hysteresis alone are built in memory and
set up by :func:`hevval.sim.simulate.setup`; the battery is driven through ONE adapter,
:func:`battery_steps`, the only place that knows the component's call signature.
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest

from hevval.emulate.battery import RcBattery
from hevval.models.battery import MODELS, RcBranches
from hevval.models.params import default_vehicle_dir, load_vehicle
from hevval.sim import battery_rc
from hevval.sim import layout as L
from hevval.sim.simulate import setup
from hevval.sim._records import params

RC = RcBattery()
NOMINAL = load_vehicle(default_vehicle_dir())
DT = 0.01
R1, R2 = 0.09, 0.12  # flat branch resistances discharging [ohm]; charging 60 % of them
CHG = 0.6


def battery_steps(st, powers, soc, v1=0.0, v2=0.0, h=0.0):
    """ADAPTER (the one place that calls battery_rc's functions taking the parameter record): the
    loop's battery, power_limits then step as run_loop calls them, over ``powers`` [W, + charging].
    Returns per step (I, U, SOC before, SOC after, v_1, v_2, h after, V_oc, source voltage e) and
    the energy statistics S."""
    P = params(st.P)
    tabs = [st.table(n) for n in ("b_soc", "b_ocv", "rc_soc", "rc_r1c", "rc_r1d", "rc_r2c", "rc_r2d")]
    k = battery_rc.coefficients.py_func(P)
    S = np.zeros(L.N_STATS)
    out = []
    for p in powers:
        e, r_d, r_c, _, _ = battery_rc.power_limits.py_func(soc, h + v1 + v2, P, tabs[0], tabs[1],
                                                            st.table("b_rd"), st.table("b_rc"))
        i, u, _, _, soc1, ocv, v1, v2, h = battery_rc.step.py_func(p, e, r_d, r_c, soc, v1, v2, h, k, S, P, *tabs)
        out.append((i, u, soc, soc1, v1, v2, h, ocv, e))
        soc = soc1
    return np.array(out), S


def pack(n, hysteresis_v=0.0, rate=RC.hysteresis_rate, taus=(RC.tau1, RC.tau2)):
    """The reference bus with an in-memory pack of ``n`` flat RC branches (R_1, R_2 discharging,
    60 % charging; time constants ``taus``, the emulated bench's by default), R_0 = 0.7 R of
    eq. (9), and hysteresis H."""
    b = NOMINAL.battery
    ones = np.ones(b.soc.size)
    rc = None
    if n:
        rc = RcBranches(soc=b.soc.copy(), r_charge=tuple(CHG * r * ones for r in (R1, R2)[:n]),
                        r_discharge=tuple(r * ones for r in (R1, R2)[:n]), tau=tuple(taus[:n]))
    raw = copy.deepcopy(NOMINAL.raw)
    sec = dict(raw["battery"])
    sec.update(model=MODELS[n], hysteresis_V=hysteresis_v, hysteresis_rate_per_C=rate)
    sec.update({f"tau{k + 1}_s": t for k, t in enumerate(taus[:n])})
    raw["battery"] = sec
    battery = replace(b, r_charge=RC.r0_share * b.r_charge, r_discharge=RC.r0_share * b.r_discharge)
    return setup(replace(NOMINAL, battery=battery, raw=raw, rc=rc), dt=DT)


def step_mean(r, tau, i, t):
    """Mean over [t, t + dt] of the branch voltage R I (1 - exp(-t / tau)) from rest."""
    return r * i * (1.0 - tau / DT * (math.exp(-t / tau) - math.exp(-(t + DT) / tau)))


@pytest.mark.parametrize("taus", [(RC.tau1,), (0.004,), (0.003, 0.006), (0.004, RC.tau2)])
def test_a_pulse_follows_the_branches_closed_form_even_faster_than_the_step(taus):
    """rc1 and rc2, also with time constants below the step (the update is exact, no stiffness
    limit): a held -80 A pulse (the power the continuous circuit takes on average over each step)
    gives back exactly -80 A, v_k = R_k I (1 - exp(-t / tau_k)), no branch beyond the model's, and
    the resistors' loss of the closed form."""
    n = len(taus)
    st = pack(n, taus=taus)
    b, i0, steps, soc0 = NOMINAL.battery, -80.0, 1500, 0.6
    rs = (R1, R2)[:n]
    powers = []
    for j in range(steps):
        t = j * DT
        s = soc0 + i0 * t / b.capacity
        u = np.interp(s, b.soc, b.ocv) + RC.r0_share * np.interp(s, b.soc, b.r_discharge) * i0
        u += sum(step_mean(r, tau, i0, t) for r, tau in zip(rs, taus))
        powers.append(u * i0)
    out, S = battery_steps(st, powers, soc0)
    t = np.arange(1, steps + 1) * DT
    assert np.max(np.abs(out[:, 0] - i0)) < 1e-9
    for col, r, tau in zip((4, 5), rs, taus):
        assert np.max(np.abs(out[:, col] - r * i0 * (1 - np.exp(-t / tau)))) < 1e-9
    if n == 1:
        assert np.all(out[:, 5] == 0.0)
    T = steps * DT
    loss = sum(r * i0 ** 2 * (T - 2 * tau * (1 - math.exp(-T / tau)) + tau / 2 * (1 - math.exp(-2 * T / tau)))
               for r, tau in zip(rs, taus))
    assert S[L.S_E_BATT_RC_LOSS] == pytest.approx(loss, rel=1e-9)
    store = sum(tau / r * out[-1, col] ** 2 / 2 for col, r, tau in zip((4, 5), rs, taus))
    assert S[L.S_E_BATT_RC_STORE] == pytest.approx(store, rel=1e-12)


@pytest.mark.parametrize("n", [0, 1, 2])
def test_the_terminal_power_is_the_demand_and_soc_is_coulomb_counted(n):
    """Whatever the pack (hysteresis alone, one or two branches): U I is the demanded power, and the
    SOC moves by eta_c I dt / Q charging, I dt / Q discharging (eq. (11))."""
    st = pack(n, hysteresis_v=RC.hysteresis_v)
    eta, q = st.P[L.P_ETA_C], NOMINAL.battery.capacity
    assert eta < 1.0
    powers = np.r_[np.full(300, 40e3), np.full(300, -60e3), np.full(200, 15e3)]
    out, _ = battery_steps(st, powers, 0.55)
    i, u, s0, s1 = out[:, 0], out[:, 1], out[:, 2], out[:, 3]
    assert np.max(np.abs(u * i - powers)) < 1e-6 * np.max(np.abs(powers))
    assert np.all(i[powers > 0] > 0) and np.all(i[powers < 0] < 0)
    assert np.max(np.abs(s1 - s0 - np.where(i > 0, eta * i, i) * DT / q)) < 1e-15
    assert np.array_equal(s0[1:], s1[:-1])


@pytest.mark.parametrize("kappa, p", [(RC.hysteresis_rate, 50e3), (1.0, 80e3)])
def test_hysteresis_alone_shifts_the_source_voltage_by_h(kappa, p):
    """No branches, H > 0: U = V_oc + h + R_0 I with h from the closed form of the hysteresis ODE,
    also at the fastest rate the key allows (1 / C: h moves most of its way in one step)."""
    st = pack(0, hysteresis_v=RC.hysteresis_v, rate=kappa)
    H = RC.hysteresis_v
    b = NOMINAL.battery
    out, S = battery_steps(st, np.full(500, p), 0.5)
    i, u, s0, h = out[:, 0], out[:, 1], out[:, 2], out[:, 6]
    q = np.cumsum(np.abs(i)) * DT
    assert np.max(np.abs(h - H * (1 - np.exp(-kappa * q)))) < 1e-12
    h_start = np.r_[0.0, h[:-1]]
    r0 = RC.r0_share * np.interp(s0, b.soc, b.r_charge)
    assert np.max(np.abs(u - (np.interp(s0, b.soc, b.ocv) + h_start + r0 * i))) < 1e-9
    assert S[L.S_E_BATT_HYST] == pytest.approx(np.sum(h_start * i) * DT, rel=1e-12)
    assert S[L.S_E_BATT_RC_LOSS] == 0.0 and S[L.S_E_BATT_RC_STORE] == 0.0


@pytest.mark.parametrize("n", [0, 2])
def test_a_discharge_beyond_the_matched_load_is_clipped_to_it(n):
    """Twice the matched-load power e^2 / 4R' asked of a rested pack: it gives e^2 / 4R' at
    I = -e / 2R', U = e / 2 (R' = R_0 + sum (1 - beta_k) R_k, beta_k = tau_k (1 - a_k) / dt)."""
    st = pack(n)
    b, soc = NOMINAL.battery, 0.5
    e = np.interp(soc, b.soc, b.ocv)
    rp = RC.r0_share * np.interp(soc, b.soc, b.r_discharge)
    for r, tau in ((R1, RC.tau1), (R2, RC.tau2))[:n]:
        rp += (1.0 - tau * (1.0 - math.exp(-DT / tau)) / DT) * r
    p_max = e * e / (4 * rp)
    out, _ = battery_steps(st, [-2.0 * p_max], soc)
    assert out[0, 0] == pytest.approx(-e / (2 * rp), rel=1e-12)
    assert out[0, 1] == pytest.approx(e / 2, rel=1e-12)


def test_at_rest_the_branches_relax_on_their_discharge_resistances():
    """After a discharge, zero power: no current, v_k decays as exp(-t / tau_k), the branch keeps
    its discharge R_k (the emulated bench's convention: charge resistances only when the power
    charges), so the capacitors' energy C_k v_k^2 / 2 goes into the resistors with no jump of C_k."""
    st = pack(2)
    out, S0 = battery_steps(st, np.full(1000, -30e3), 0.6)
    v1, v2 = out[-1, 4], out[-1, 5]
    both, S = battery_steps(st, np.r_[np.full(1000, -30e3), np.zeros(500)], 0.6)
    rest = both[1000:]
    t = np.arange(1, 501) * DT
    assert np.all(rest[:, 0] == 0.0)
    assert np.max(np.abs(rest[:, 4] - v1 * np.exp(-t / RC.tau1))) < 1e-12
    assert np.max(np.abs(rest[:, 5] - v2 * np.exp(-t / RC.tau2))) < 1e-12
    stored = RC.tau1 / R1 * v1 ** 2 / 2 + RC.tau2 / R2 * v2 ** 2 / 2
    assert S0[L.S_E_BATT_RC_STORE] == pytest.approx(stored, rel=1e-12)
    left = RC.tau1 / R1 * rest[-1, 4] ** 2 / 2 + RC.tau2 / R2 * rest[-1, 5] ** 2 / 2
    assert S[L.S_E_BATT_RC_STORE] == pytest.approx(left, rel=1e-12)
    assert S[L.S_E_BATT_RC_LOSS] - S0[L.S_E_BATT_RC_LOSS] == pytest.approx(stored - left, rel=1e-9)
    assert abs(S[L.S_E_BATT_RC_SWITCH]) < 1e-9  # one C_k throughout: nothing switched in


@pytest.mark.parametrize("p", [0.5, 2e3, -0.5])
def test_any_charging_power_takes_the_charge_resistances(p):
    """However small the charging power, the pack is on its charge resistances (R_0 of eq. (9)
    and the branches' charge columns), discharging on the discharge ones: the current of a rested
    pack is the root of (e + R' I) I = p with R' = R_0 + sum (1 - beta_k) R_k of that direction."""
    st = pack(2)
    b, soc = NOMINAL.battery, 0.5
    e = np.interp(soc, b.soc, b.ocv)
    chg = p > 0
    rp = RC.r0_share * np.interp(soc, b.soc, b.r_charge if chg else b.r_discharge)
    for r, tau in ((R1, RC.tau1), (R2, RC.tau2)):
        rp += (1.0 - tau * (1.0 - math.exp(-DT / tau)) / DT) * r * (CHG if chg else 1.0)
    i = 2 * p / (e + math.sqrt(e * e + 4 * rp * p))  # the root, written without cancellation
    out, _ = battery_steps(st, [p], soc)
    assert out[0, 0] == pytest.approx(i, rel=1e-9)
    # and the charge counts with the coulombic efficiency however small it is (eq. (11))
    eta = st.P[L.P_ETA_C] if chg else 1.0
    assert out[0, 3] - out[0, 2] == pytest.approx(eta * i * DT / b.capacity, rel=1e-4)  # SOC rounding: 3e-7
    assert out[0, 1] == pytest.approx(e + rp * i, rel=1e-15, abs=1e-12)
    assert out[0, 1] - e == pytest.approx(rp * i, rel=1e-6)
