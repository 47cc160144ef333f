"""The RC battery with OCV hysteresis inside the simulator loop (issue 12 item 7, hevval/sim/battery_rc.py).

References: the closed form of an RC circuit under a constant current, the models' own
rc_filter / rc_terminal_voltage, the closed form of the hysteresis ODE, the R-int pack (eq. (8)),
and the energy balance.
"""

from __future__ import annotations

import shutil
from dataclasses import replace

import numpy as np
import pytest

from hevval.emulate.battery import RcBattery, rc_vehicle
from hevval.models import battery as mb
from hevval.models.params import default_vehicle_dir, load_vehicle
from hevval.sim import battery, battery_rc
from hevval.sim import layout as L
from hevval.sim.cycles import Cycle
from hevval.sim.simulate import energy_balance, setup, simulate
from hevval.sim._records import params

RC = RcBattery()
NOMINAL = load_vehicle(default_vehicle_dir())
DT = 0.01
# a bus cruising at 30 km/h for three minutes: a long electric discharge at mu = 1 from SOC 0.75
CRUISE = Cycle("cruise", np.array([0, 5, 25, 205, 225, 235.0]), np.array([0, 0, 30, 30, 0, 0]) / 3.6)


def make_rc_vehicle(d, hysteresis_v=0.0, rate=RC.hysteresis_rate):
    """The reference bus as a vehicle directory with an rc2 pack (the identify command's format):
    R_0 = r0_share R in the battery table, R_1, R_2 in rc_table, tau in vehicle.toml."""
    shutil.copytree(default_vehicle_dir(), d)
    b = NOMINAL.battery
    rows = ["soc,ocv_V,r_discharge_ohm,r_charge_ohm"] + [
        f"{s!r},{v!r},{RC.r0_share * rd!r},{RC.r0_share * rc!r}"
        for s, v, rd, rc in zip(b.soc.tolist(), b.ocv.tolist(), b.r_discharge.tolist(), b.r_charge.tolist())]
    (d / "battery_pack.csv").write_text("\n".join(rows) + "\n")
    rows = ["soc,r1_charge_ohm,r1_discharge_ohm,r2_charge_ohm,r2_discharge_ohm"] + [
        f"{s!r},{RC.r1_share * rc!r},{RC.r1_share * rd!r},{RC.r2_share * rc!r},{RC.r2_share * rd!r}"
        for s, rd, rc in zip(b.soc.tolist(), b.r_discharge.tolist(), b.r_charge.tolist())]
    (d / "battery_rc.csv").write_text("\n".join(rows) + "\n")
    toml = d / "vehicle.toml"
    text = toml.read_text()
    text = text.replace("hysteresis_V = 0.0", f"hysteresis_V = {hysteresis_v!r}")
    text = text.replace("hysteresis_rate_per_C = 0.002", f"hysteresis_rate_per_C = {rate!r}")
    text = text.replace('table = "battery_pack.csv"', 'table = "battery_pack.csv"\nmodel = "rc2"\n'
                        f'rc_table = "battery_rc.csv"\ntau1_s = {RC.tau1!r}\ntau2_s = {RC.tau2!r}')
    toml.write_text(text)
    return d


@pytest.fixture(scope="module")
def rc_dir(tmp_path_factory):
    return make_rc_vehicle(tmp_path_factory.mktemp("rc") / "bus")


@pytest.fixture(scope="module")
def rch_dir(tmp_path_factory):
    return make_rc_vehicle(tmp_path_factory.mktemp("rch") / "bus", hysteresis_v=RC.hysteresis_v)


def _flat(st, r1=0.09, r2=0.12):
    """``st`` with SOC-independent branch resistances [ohm] (the closed form needs constant R_k):
    ``r1``, ``r2`` discharging, 60 % of them charging."""
    n = st.table("rc_soc").size
    return st.with_tables(rc_r1c=np.full(n, 0.6 * r1), rc_r1d=np.full(n, r1), rc_r2c=np.full(n, 0.6 * r2),
                          rc_r2d=np.full(n, r2))


def _tables(st):
    return [st.table(n) for n in ("b_soc", "b_ocv", "rc_soc", "rc_r1c", "rc_r1d", "rc_r2c", "rc_r2d")]


def _run(st, powers, soc, v1=0.0, v2=0.0, h=0.0):
    """The loop's battery (power_limits then step, as run_loop calls them) over ``powers`` [W]."""
    P, b = st.P, _tables(st)
    k = battery_rc.coefficients.py_func(params(P))
    S = np.zeros(L.N_STATS)
    out = []
    for p in powers:
        voc, r_d, r_c, p_dis, p_chg = battery_rc.power_limits.py_func(soc, h + v1 + v2, params(P), b[0], b[1],
                                                                    st.table("b_rd"), st.table("b_rc"))
        i, u, u_r, i_eff, soc1, ocv, v1, v2, h = battery_rc.step.py_func(p, voc, r_d, r_c, soc, v1, v2, h, k, S, params(P), *b)
        out.append((i, u, u_r, soc, ocv, v1, v2, h, p_dis))
        soc = soc1
    return np.array(out), S


def test_constant_current_pulse_against_the_closed_form(rc_dir):
    """A 60 s, -80 A pulse: the power that the continuous RC circuit takes on average over each
    step (closed form) makes the loop's step return exactly that current, the branches sit on
    R_k I (1 - exp(-t / tau_k)), and the models' rc_filter / rc_terminal_voltage agree."""
    st = _flat(setup(str(rc_dir), dt=DT))
    b, i0, n, soc0 = NOMINAL.battery, -80.0, 6000, 0.6
    t = np.arange(n) * DT
    soc = soc0 + i0 * t / st.P[L.P_CAPACITY]
    r0 = RC.r0_share * np.interp(soc, b.soc, b.r_discharge)
    voc = np.interp(soc, b.soc, b.ocv)
    mean_v = np.zeros(n)  # step mean of R I (1 - exp(-t / tau)) over [t, t + dt]
    for r, tau in ((0.09, RC.tau1), (0.12, RC.tau2)):
        mean_v += r * i0 * (1.0 - tau / DT * (np.exp(-t / tau) - np.exp(-(t + DT) / tau)))
    u_mean = voc + r0 * i0 + mean_v
    out, S = _run(st, u_mean * i0, soc0)
    i, u, v1, v2 = out[:, 0], out[:, 1], out[:, 5], out[:, 6]
    assert np.max(np.abs(i - i0)) < 1e-9
    assert np.max(np.abs(u - u_mean)) < 1e-9
    assert np.max(np.abs(v1 - 0.09 * i0 * (1 - np.exp(-(t + DT) / RC.tau1)))) < 1e-9
    assert np.max(np.abs(v2 - 0.12 * i0 * (1 - np.exp(-(t + DT) / RC.tau2)))) < 1e-9
    # the models' branch filter on the same (held) current: the same samples
    assert np.max(np.abs(v1 - mb.rc_filter(np.full(n + 1, 0.09 * i0), DT, RC.tau1)[1:])) < 1e-9
    # the models' terminal voltage is the instantaneous one at the step's start; the loop's the
    # step mean: they differ by (1 - beta_k)(R_k I - v_k) < R_k |I| dt / (2 tau_k) per branch
    p = replace(b, r_discharge=RC.r0_share * b.r_discharge, r_charge=RC.r0_share * b.r_charge)
    rc = mb.RcBranches(soc=b.soc, r_charge=(np.full(b.soc.size, 0.09), np.full(b.soc.size, 0.12)),
                       r_discharge=(np.full(b.soc.size, 0.09), np.full(b.soc.size, 0.12)), tau=(RC.tau1, RC.tau2))
    u_model = mb.rc_terminal_voltage(t, i, soc, p, rc)
    bound = (0.09 / RC.tau1 + 0.12 / RC.tau2) * abs(i0) * DT / 2
    assert np.max(np.abs(u - u_model)) <= bound * 1.0001
    assert np.max(np.abs(u - u_model)) > 0.5 * bound  # the step mean, not the start value
    # energy: the resistors' loss int R I^2 (1 - exp(-t / tau))^2 dt, the capacitors' energy now
    # C v^2 / 2, nothing from a change of C (constant R_k, one sign of I)
    T = n * DT
    loss = sum(r * i0 ** 2 * (T - 2 * tau * (1 - np.exp(-T / tau)) + tau / 2 * (1 - np.exp(-2 * T / tau)))
               for r, tau in ((0.09, RC.tau1), (0.12, RC.tau2)))
    assert S[L.S_E_BATT_RC_LOSS] == pytest.approx(loss, rel=1e-9)
    assert S[L.S_E_BATT_RC_STORE] == pytest.approx(RC.tau1 / 0.09 * v1[-1] ** 2 / 2 + RC.tau2 / 0.12 * v2[-1] ** 2 / 2,
                                                   rel=1e-12)
    assert abs(S[L.S_E_BATT_RC_SWITCH]) < 1e-9
    # the voltage sags by the branches on top of R_0: after 60 s, R_1 I and 63 % of R_2 I
    assert u[-1] - (voc[-1] + r0[-1] * i0) == pytest.approx(i0 * (0.09 + 0.12 * (1 - np.exp(-1))), rel=1e-3)


def test_hysteresis_goes_to_plus_h_charging_and_minus_h_discharging_at_the_closed_form_rate(rch_dir):
    st = setup(str(rch_dir), dt=DT)
    H, kappa = st.P[L.P_HYST_V], st.P[L.P_HYST_RATE]
    assert H == RC.hysteresis_v and kappa == RC.hysteresis_rate
    n = 4000  # 40 s at 50 kW: ~ 6000 C each way, 12 / kappa
    out, S = _run(st, np.r_[np.full(n, 50e3), np.full(n, -50e3)], 0.6)
    i, h = out[:, 0], out[:, 7]
    q = np.cumsum(np.abs(i)) * DT  # charge through the pack [C] after each step
    up = H + (0.0 - H) * np.exp(-kappa * q[:n])
    assert np.max(np.abs(h[:n] - up)) < 1e-9
    down = -H + (up[-1] + H) * np.exp(-kappa * (q[n:] - q[n - 1]))
    assert np.max(np.abs(h[n:] - down)) < 1e-9
    assert h[n - 1] == pytest.approx(H, rel=0.01) and h[-1] == pytest.approx(-H, rel=0.01)
    # the hysteresis takes h I: positive on both legs once h follows sign I
    assert S[L.S_E_BATT_HYST] > 0.0


def test_the_hcu_discharge_limit_is_lower_after_a_long_discharge(rc_dir):
    """Polarised by 3 minutes at -60 A, the pack's discharge limit at that SOC is below the rested
    pack's (same SOC, branches at zero): the source voltage the limit is made from is lower."""
    st = setup(str(rc_dir), dt=DT)
    P = st.P
    out, _ = _run(st, np.full(18000, -20e3), 0.7)
    soc, v1, v2 = out[-1, 3], out[-1, 5], out[-1, 6]
    assert v1 < -1.0 and v2 < -2.0
    tabs = (st.table("b_soc"), st.table("b_ocv"), st.table("b_rd"), st.table("b_rc"))
    e_pol, _, _, p_pol, _ = battery_rc.power_limits.py_func(soc, v1 + v2, params(P), *tabs)
    e_rest, _, _, p_rest, _ = battery_rc.power_limits.py_func(soc, 0.0, params(P), *tabs)
    assert e_pol == pytest.approx(e_rest + v1 + v2, abs=1e-9)
    assert p_pol < 0.97 * p_rest
    # and the R-int limit is the same function of V_oc and R (the rested pack, R_0 = r0_share R)
    assert battery.power_limits.py_func(soc, params(P), *tabs)[3] == p_rest


def test_an_rc2_vehicle_sags_more_than_rint_in_a_long_discharge(rc_dir):
    kw = dict(mu=1.0, adapt=False, soc0=0.75)
    rint = simulate(CRUISE, **kw).run
    rc = simulate(CRUISE, str(rc_dir), **kw).run
    t = rc.t
    cruise = (t > 100) & (t < 200)
    assert np.all(rc["battery.current"][cruise] < -30) and np.all(rint["battery.current"][cruise] < -30)
    assert np.all(rc["battery.voltage"][cruise] < rint["battery.voltage"][cruise] - 3.0)
    # the sag beyond the R-int pack at the same current and SOC is the diffusion branch, ~R_2 I
    i, soc = rc["battery.current"], rc["battery.soc"]
    extra = rc["battery.voltage"] - mb.terminal_voltage(i, soc, NOMINAL.battery)
    k = np.searchsorted(t, 200.0)
    r2 = RC.r2_share * np.interp(soc[k], NOMINAL.battery.soc, NOMINAL.battery.r_discharge)
    assert extra[k] == pytest.approx(r2 * i[k] * (1 - np.exp(-175 / RC.tau2)), rel=0.1)


def test_energy_balance_closes_on_ctcbc_with_the_rc2_hysteresis_pack(rch_dir):
    res = simulate("ctcbc", str(rch_dir))
    flows, _, rel = energy_balance(res.stats)
    assert abs(rel) < 1e-9
    assert flows["battery_rc_loss"] > 10e3 and flows["battery_hysteresis"] > 0.0
    assert flows["battery_rc_storage"] >= 0.0 and flows["battery_rc_switch"] != 0.0
    # without the new terms the balance would be open by their sum
    open_rel = (flows["battery_rc_loss"] + flows["battery_rc_storage"] + flows["battery_hysteresis"]
                - flows["battery_rc_switch"]) / (flows["fuel_chemical"] + abs(flows["battery_chemical_out"]))
    assert abs(open_rel) > 1e-3


def test_a_change_of_branch_capacitance_is_booked_as_the_switch_term(rc_dir):
    """Discharge then charge with a charge resistance 60 % of the discharge one: at the reversal
    C_k = tau_k / R_k grows at the same v_k, and the switch term is exactly that jump of energy."""
    st = _flat(setup(str(rc_dir), dt=DT))
    out, S = _run(st, np.r_[np.full(3000, -30e3), np.full(10, 5e3)], 0.6)
    v1, v2 = out[2999, 5], out[2999, 6]  # at the reversal
    jump = sum(tau / 2 * (1 / (0.6 * r) - 1 / r) * v ** 2 for r, tau, v in ((0.09, RC.tau1, v1), (0.12, RC.tau2, v2)))
    assert S[L.S_E_BATT_RC_SWITCH] == pytest.approx(jump, rel=1e-9)
    e_now = sum(tau / (2 * 0.6 * r) * out[-1, k] ** 2 for r, tau, k in ((0.09, RC.tau1, 5), (0.12, RC.tau2, 6)))
    assert S[L.S_E_BATT_RC_STORE] == pytest.approx(e_now, rel=1e-12)


def test_truth_rc_vehicle_is_the_directory_vehicle(rc_dir):
    """emulate.battery.rc_vehicle (in memory, no CSV) sets up the same loop as the directory."""
    a = setup(str(rc_dir))
    b = setup(rc_vehicle(NOMINAL, RC, hysteresis=False))
    assert np.allclose(a.P, b.P, rtol=1e-12, atol=0)
    for n in L.TABLE_NAMES:
        assert np.allclose(a.table(n), b.table(n), rtol=1e-12, atol=0), n
    c = setup(rc_vehicle(NOMINAL, RC, hysteresis=True))
    assert c.P[L.P_HYST_V] == RC.hysteresis_v and c.P[L.P_N_BRANCHES] == 2


def test_rint_path_is_bit_identical_to_the_rint_battery():
    """Switched off (no branches, H = 0: the reference bus) the loop's battery is the R-int step
    of eqs. (8)-(11) bit for bit and books nothing of its own.  (HWFET's channels from ``hevval
    simulate`` were compared byte for byte against the commit before the RC battery: identical;
    that needs a run of that commit, so it is not repeated here.)"""
    st = setup()
    P, b = st.P, _tables(st)
    k = battery_rc.coefficients.py_func(params(P))
    S = np.zeros(L.N_STATS)
    tabs = (st.table("b_soc"), st.table("b_ocv"), st.table("b_rd"), st.table("b_rc"))
    for soc in (0.31, 0.5, 0.6543, 0.79):
        lim = battery.power_limits.py_func(soc, params(P), *tabs)
        assert battery_rc.power_limits.py_func(soc, 0.0, params(P), *tabs) == lim
        for p in (-120e3, -3e3, 0.0, 2.5e3, 80e3):
            i, u, r, i_eff, soc1 = battery.step(p, lim[0], lim[1], lim[2], soc, params(P))  # compiled, as delegated to
            got = battery_rc.step.py_func(p, lim[0], lim[1], lim[2], soc, 0.0, 0.0, 0.0, k, S, params(P), *b)
            assert got == (i, u, r * i, i_eff, soc1, lim[0], 0.0, 0.0, 0.0)
    assert not S.any()


def test_nominal_channels_do_not_depend_on_the_off_variant(tmp_path):
    """model = "rint" said explicitly and another hysteresis rate (H = 0): the same bits."""
    d = tmp_path / "bus"
    shutil.copytree(default_vehicle_dir(), d)
    toml = d / "vehicle.toml"
    toml.write_text(toml.read_text().replace('table = "battery_pack.csv"', 'table = "battery_pack.csv"\nmodel = "rint"')
                    .replace("hysteresis_rate_per_C = 0.002", "hysteresis_rate_per_C = 0.5"))
    a, b = simulate("ece15"), simulate("ece15", str(d))
    for name in a.run.names:
        assert np.array_equal(a.run[name], b.run[name]), name
    assert np.array_equal(a.stats, b.stats)


@pytest.mark.parametrize("edit, message", [
    (("hysteresis_V = 0.0", "hysteresis_V = -0.1"), "'hysteresis_V' = -0.1 outside"),
    (("hysteresis_rate_per_C = 0.002", "hysteresis_rate_per_C = 3.0"), "'hysteresis_rate_per_C' = 3.0 outside"),
])
def test_bad_hysteresis_keys_are_refused_naming_the_key(tmp_path, edit, message):
    from hevval.core.errors import HevvalInputError

    d = tmp_path / "bus"
    shutil.copytree(default_vehicle_dir(), d)
    toml = d / "vehicle.toml"
    toml.write_text(toml.read_text().replace(*edit))
    with pytest.raises(HevvalInputError, match=message):
        setup(str(d))


def test_a_zero_branch_resistance_is_refused(tmp_path):
    from hevval.core.errors import HevvalInputError

    d = make_rc_vehicle(tmp_path / "bus")
    csv = d / "battery_rc.csv"
    lines = csv.read_text().splitlines()
    s = lines[3].split(",")
    s[2] = "0.0"
    lines[3] = ",".join(s)
    csv.write_text("\n".join(lines) + "\n")
    with pytest.raises(HevvalInputError, match="r1_discharge_ohm must be positive"):
        setup(str(d))


def test_cli_simulates_an_rc_vehicle(cli, rch_dir, tmp_path):
    code, out, err = cli("simulate", "--cycle", "ece15", "--vehicle", rch_dir, "-o", tmp_path / "sim.csv", "--summary")
    assert code == 0, err
    assert (tmp_path / "sim.csv").exists() and "energy balance" in out
