"""The loop's components, one step at a time, against hevval.models and closed forms.

Run as plain Python (``py_func``: the component's own source, its compiled helpers), so a
change of a component is seen without compiling the loop, and a mutation tool can run them.
"""

import math

import numpy as np
import pytest

from hevval.models import default_vehicle_dir, load_vehicle
from hevval.models import battery as mb
from hevval.models import engine as me
from hevval.sim import amt, battery, engine
from hevval.sim import layout as L
from hevval.sim.simulate import setup
from hevval.sim.states import ENGAGED, NEUTRAL, SPEED_TEST
from hevval.sim._records import params

VEH = load_vehicle(default_vehicle_dir())
ST = setup()
P = ST.P
T = {n: ST.table(n) for n in L.TABLE_NAMES}
B = VEH.battery


BATT = (T["b_soc"], T["b_ocv"], T["b_rd"], T["b_rc"])


@pytest.mark.parametrize("soc", [0.35, 0.5, 0.62, 0.78])
def test_battery_limits_are_the_voltage_bounds(soc):
    voc, r_d, r_c, p_dis, p_chg = battery.power_limits.py_func(soc, params(P), *BATT)
    assert voc == pytest.approx(float(mb.open_circuit_voltage(soc, B)), rel=1e-12)
    assert r_d == pytest.approx(float(mb.internal_resistance(soc, -1.0, B)), rel=1e-12)
    assert r_c == pytest.approx(float(mb.internal_resistance(soc, 1.0, B)), rel=1e-12)
    # at the discharge limit the terminal voltage is V_min (or the pack is near its matched load)
    i = float(mb.current_from_power(-p_dis, soc, B))
    u = float(mb.terminal_voltage(i, soc, B))
    assert u == pytest.approx(B.voltage_min, abs=1e-6) or p_dis == pytest.approx(0.95 * voc * voc / (4 * r_d))
    assert p_dis <= 0.95 * voc * voc / (4 * r_d) + 1e-9
    # at the charge limit the current is (V_max - V_oc) / R_c: U = V_max
    i = float(mb.current_from_power(p_chg, soc, B))
    assert float(mb.terminal_voltage(i, soc, B)) == pytest.approx(B.voltage_max, abs=1e-6)


def test_battery_limits_close_outside_the_soc_window():
    assert battery.power_limits.py_func(B.soc_min, params(P), *BATT)[3] == 0.0
    assert battery.power_limits.py_func(B.soc_max, params(P), *BATT)[4] == 0.0
    assert battery.power_limits.py_func(0.5 * (B.soc_min + B.soc_max), params(P), *BATT)[3] > 0.0


@pytest.mark.parametrize("p_term", [-60e3, -5e3, 0.0, 4e3, 45e3])
def test_battery_step_is_eqs_8_to_11(p_term):
    soc = 0.6
    voc, r_d, r_c = battery.power_limits.py_func(soc, params(P), *BATT)[:3]
    i_b, u_b, r_b, i_eff, soc1 = battery.step.py_func(p_term, voc, r_d, r_c, soc, params(P))
    i_ref = float(mb.current_from_power(p_term, soc, B))
    assert i_b == pytest.approx(i_ref, rel=1e-12, abs=1e-12)
    assert u_b == pytest.approx(float(mb.terminal_voltage(i_ref, soc, B)), rel=1e-12)
    assert u_b * i_b == pytest.approx(p_term, rel=1e-9, abs=1e-6)  # the power is delivered
    eta = B.coulombic_efficiency if i_ref > 0 else 1.0
    # (SOC_1 - SOC_0 carries the rounding of SOC ~ 0.6: 1e-16 / 3e-6 relative)
    assert soc1 - soc == pytest.approx(eta * i_ref * P[L.P_DT] / B.capacity, rel=1e-9, abs=1e-18)


def test_engine_step_is_the_maps():
    a = math.exp(-P[L.P_DT] / P[L.P_THR_TAU])
    w = 150.0
    thr, t_e, mf = engine.step.py_func(0.2, 0.8, a, w, T["fl_x"], T["fl_max"], T["fl_mot"], T["fm_x"], T["fm_y"],
                                       T["fm_z"])
    assert thr == pytest.approx(0.8 + (0.2 - 0.8) * a, rel=1e-12)  # exact first-order lag
    assert t_e == pytest.approx(float(me.torque(thr, w, VEH.engine)), rel=1e-9)
    assert mf == pytest.approx(float(me.fuel_rate(t_e, w, VEH.engine)), rel=1e-9)


def test_ecu_modes():
    args = (T["fl_x"], T["fl_max"], T["fl_mot"])
    w_idle = P[L.P_W_IDLE]
    # speed mode: PI on the speed error with feed-forward
    thr, mode, i_idle, i_spd, w_ref = engine.ecu.py_func(True, True, 100.0, 110.0, 50.0, 0.0, 900.0, w_idle,
                                                        5.0, 7.0, params(P), *args)
    assert mode == engine.ENG_SPEED and i_idle == 0.0
    assert i_spd == pytest.approx(7.0 + P[L.P_SPD_KI] * 10.0 * P[L.P_DT])
    # clutch open: idle control, the reference is the idle speed
    thr, mode, i_idle, i_spd, w_ref = engine.ecu.py_func(False, False, w_idle - 5.0, 0.0, 0.0, 300.0, 900.0,
                                                        w_idle, 0.0, 3.0, params(P), *args)
    assert mode == engine.ENG_IDLE and w_ref == w_idle and i_spd == 0.0 and i_idle > 0.0
    # locked above idle: the torque target
    thr, mode, *_ = engine.ecu.py_func(False, True, 150.0, 0.0, 0.0, 300.0, 900.0, w_idle, 1.0, 1.0, params(P), *args)
    assert mode == engine.ENG_THROTTLE
    assert float(me.torque(thr, 150.0, VEH.engine)) == pytest.approx(300.0, rel=1e-6)


def test_amt_state_machine_and_synchroniser():
    ratios = T["ratios"]
    m_eff = P[L.P_MASS] + P[L.P_WHEEL_INERTIA] / P[L.P_WHEEL_RADIUS] ** 2
    # engaged, new gear asked, torque above the threshold: stays in
    out = amt.step.py_func(ENGAGED, 2, 3, 10 * P[L.P_T_DIS], 150.0, 40.0, 8.0, 150.0, 0.0, True, m_eff, ratios, params(P))
    assert out[0] == ENGAGED and out[1] == 2
    out = amt.step.py_func(ENGAGED, 2, 3, 0.5 * P[L.P_T_DIS], 150.0, 40.0, 8.0, 150.0, 0.0, True, m_eff, ratios, params(P))
    assert out[0] == NEUTRAL and out[1] == 0
    w_out = 40.0
    w_tgt = ratios[2] * w_out
    out = amt.step.py_func(NEUTRAL, 0, 3, 0.0, w_tgt + 0.5 * P[L.P_W_SYNC], w_out, 8.0, 150.0, 0.0, False, m_eff,
                           ratios, params(P))
    assert out[0] == SPEED_TEST and out[2] == 0.0
    # after the minimum speed-testing time: engaged; momentum kept, the loss is the impact's
    v = w_out * P[L.P_WHEEL_RADIUS] / P[L.P_I0]
    w_in = w_tgt + 0.5 * P[L.P_W_SYNC]
    st, gear, t_st, w_in1, v1, w_out1, w_e1, e = amt.step.py_func(
        SPEED_TEST, 0, 3, 0.0, w_in, w_out, v, 170.0, P[L.P_T_SPEEDTEST], False, m_eff, ratios, params(P))
    assert st == ENGAGED and gear == 3
    kk = ratios[2] * P[L.P_I0] / P[L.P_WHEEL_RADIUS]
    j_up = P[L.P_J_IN] + P[L.P_J_M]
    j_v = m_eff / kk ** 2
    assert j_up * w_in + j_v * w_tgt == pytest.approx((j_up + j_v) * w_in1, rel=1e-12)
    assert v1 == pytest.approx(w_in1 / kk, rel=1e-12) and w_e1 == 170.0  # clutch open: the engine is not hit
    ke0 = 0.5 * j_up * w_in ** 2 + 0.5 * j_v * w_tgt ** 2
    ke1 = 0.5 * (j_up + j_v) * w_in1 ** 2
    assert e == pytest.approx(ke0 - ke1, rel=1e-9)


def test_battery_discharge_limit_where_v_min_binds():
    """On the bus the matched-load bound is the lower one, so the V_min term never binds (a
    mutant 'V_oc + V_min' survived cosmic-ray); with V_min at 90 % of V_oc it does: the
    terminal voltage at the discharge limit is V_min."""
    soc = 0.6
    voc = float(mb.open_circuit_voltage(soc, B))
    P2 = P.copy()
    P2[L.P_V_MIN] = 0.9 * voc
    p_dis = battery.power_limits.py_func(soc, params(P2), *BATT)[3]
    assert p_dis < 0.95 * voc * voc / (4 * float(mb.internal_resistance(soc, -1.0, B)))
    i = float(mb.current_from_power(-p_dis, soc, B))
    assert float(mb.terminal_voltage(i, soc, B)) == pytest.approx(0.9 * voc, rel=1e-9)
