"""The components' steps over their state records (engine.advance, clutch.actuate/advance,
clutch_friction.warm, amt.advance, shaft.advance, battery_rc.limits/advance, driver, motor,
mu, follow).

Each record-level step must (a) give exactly what its equation functions give for the same
scalars, and (b) carry every field it does not own through unchanged and in its place.  The
states are filled with distinct sentinel values, so a constructor with two fields swapped
(``ClutchState(state, pos, heat, temp)``) or a field dropped for a neighbour fails here.
Run as plain Python (``py_func``), like tests/test_sim_components.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hevval.sim import amt, battery_rc, clutch, clutch_friction, driveline, driver, engine, engine_delay, motor, record, shaft
from hevval.sim import layout as L
from hevval.sim._records import (AmtState, BatteryState, ClutchState, DriverState, EngineState, MotorState, MuState,
                                 VehicleState, WatchState, params)
from hevval.sim.hcu import strategy
from hevval.sim.simulate import setup
from hevval.sim.states import ENGAGED, LOCK, NEUTRAL, SLIP

ST = setup()
P = ST.P
p = params(P)
T = {n: ST.table(n) for n in L.TABLE_NAMES}
ENG_MAPS = (T["fl_x"], T["fl_max"], T["fl_mot"])
FUEL = (T["fm_x"], T["fm_y"], T["fm_z"])
BATT = (T["b_soc"], T["b_ocv"], T["b_rd"], T["b_rc"])
RC = (T["rc_soc"], T["rc_r1c"], T["rc_r1d"], T["rc_r2c"], T["rc_r2d"])
M_EFF = p.body.mass + p.body.wheel_inertia / p.body.wheel_radius ** 2
#: a vehicle state whose every field is its own number
VEH = VehicleState(8.5, 1234.5, 150.25, 152.75, 0.0125, -0.375)


def py(f):
    return getattr(f, "py_func", f)


def test_engine_advance_is_the_ecu_the_delay_and_the_engine():
    buf = np.zeros(8)
    ring, i0 = engine_delay.start(buf, 0.03, p.run.dt)  # 3 steps of delay
    buf[:ring] = [0.11, 0.22, 0.33, 0.44][:ring]
    es = EngineState(0.31, 12.5, -3.25, i0)
    args = (False, True, 150.0, 0.0, 0.0, 420.0, 900.0)  # throttle mode, locked, at 150 rad/s
    out = py(engine.advance)(es, *args, buf.copy(), ring, 0.9, p, *ENG_MAPS, *FUEL)
    es1, thr_cmd, mode, w_ref, t_e, mf = out
    # the same by hand: ECU, ring, lag and maps
    cmd, m, i_idle, i_spd, w_ref2 = py(engine.ecu)(*args, p.engine.w_idle, es.i_idle, es.i_spd, p, *ENG_MAPS)
    b = buf.copy()
    thr_d, ring_i = engine_delay.step(b, ring, es.ring_i, cmd)
    thr, t_e2, mf2 = py(engine.step)(es.thr, thr_d, 0.9, 150.0, *ENG_MAPS, *FUEL)
    assert (thr_cmd, mode, w_ref, t_e, mf) == (cmd, m, w_ref2, t_e2, mf2)
    assert es1 == EngineState(thr, i_idle, i_spd, ring_i)
    assert thr_d == buf[(i0 + 1) % ring]  # the command of N steps ago reached the engine


def test_clutch_actuate_moves_only_the_position_and_reads_the_temperature():
    cs = ClutchState(SLIP, 0.25, 312.5, 4567.0)
    cs1, cap = py(clutch.actuate)(cs, 0.5, 0.8, T["c_x"], T["c_t"], True, 30.0, params(ST.with_params(
        cl_slip_gain=0.05, cl_fade=0.0015).P))
    assert cs1.state == SLIP and cs1.temp == 312.5 and cs1.heat == 4567.0
    assert cs1.pos == pytest.approx(0.8 * 0.25 + 0.2 * 0.5, rel=1e-15)
    p_true = params(ST.with_params(cl_slip_gain=0.05, cl_fade=0.0015).P)
    assert cap == clutch_friction.capacity(cs1.pos, T["c_x"], T["c_t"], True, 30.0, 312.5, p_true)
    # the temperature of the state is the one the friction sees: hotter facings, less capacity
    _c, cap_cold = py(clutch.actuate)(cs._replace(temp=150.0), 0.5, 0.8, T["c_x"], T["c_t"], True, 30.0, p_true)
    assert cap_cold > cap > 0.0


def test_clutch_friction_warm_moves_only_the_thermal_node():
    S = np.zeros(L.N_STATS)
    S[L.S_E_CLUTCH_LOSS] = 5000.0
    S[L.S_CLUTCH_TEMP_MAX] = -1e9
    cs = ClutchState(LOCK, 0.375, 95.5, 1000.0)
    cs1 = py(clutch_friction.warm)(cs, 0.01, 0.002, S, p)
    temp, booked = clutch_friction.heat.py_func(95.5, 1000.0, 0.01, 0.002, S.copy(), p)
    assert cs1 == ClutchState(LOCK, 0.375, temp, booked) and booked == 5000.0 and temp != 95.5


@pytest.mark.parametrize("engaged", [True, False])
def test_clutch_advance_is_state_step_and_carries_the_rest(engaged):
    cs = ClutchState(SLIP, 0.4375, 88.5, 777.0)
    kk = T["ratios"][1] * p.driveline.i0 / p.body.wheel_radius
    args = (engaged, 600.0, 50.0, 900.0)
    cs1, t_c, veh1, e = py(clutch.advance)(cs, *args, VEH, kk, 0.97, 0.0, 1500.0, M_EFF, 120.0, p)
    want = clutch.state_step(SLIP, *args, VEH.w_e, VEH.w_in, VEH.v, kk, 0.97, 0.0, 1500.0, M_EFF, 120.0, p)
    assert (cs1.state, t_c, veh1.w_e, veh1.w_in, veh1.v, e) == want
    assert (cs1.pos, cs1.temp, cs1.heat) == (0.4375, 88.5, 777.0)
    assert (veh1.x, veh1.twist, veh1.rel) == (VEH.x, VEH.twist, VEH.rel)


def test_amt_advance_is_amt_step_and_carries_the_rest():
    ratios = T["ratios"]
    w_out = VEH.v * p.driveline.i0 / p.body.wheel_radius
    w_in = ratios[2] * w_out + 0.3 * p.amt.w_sync  # inside the window of third
    veh = VEH._replace(w_in=w_in)
    ams = AmtState(2, 0, p.amt.t_speedtest)  # speed testing, long enough: engages
    ams1, veh1, w_out1, e = py(amt.advance)(ams, 3, 0.0, veh, w_out, False, M_EFF, ratios, p)
    want = amt.step(2, 0, 3, 0.0, w_in, w_out, veh.v, veh.w_e, p.amt.t_speedtest, False, M_EFF, ratios, p)
    assert (ams1.state, ams1.gear, ams1.speedtest_t, veh1.w_in, veh1.v, w_out1, veh1.w_e, e) == want
    assert ams1.state == ENGAGED and ams1.gear == 3 and e > 0.0  # the synchroniser's impact happened
    assert (veh1.x, veh1.twist, veh1.rel) == (veh.x, veh.twist, veh.rel)
    ams2, veh2, *_ = py(amt.advance)(AmtState(ENGAGED, 2, 0.0), 3, 0.0, veh, w_out, False, M_EFF, ratios, p)
    assert ams2 == AmtState(NEUTRAL, 0, 0.0) and veh2 == veh  # out of gear: nothing moves


@pytest.mark.parametrize("compliant", [False, True])
def test_shaft_advance_integrates_the_distance_with_the_mean_speed(compliant):
    P2 = ST.with_params(drv_compliant=float(compliant)).P
    S = np.zeros(L.N_STATS)
    kk = T["ratios"][1] * p.driveline.i0 / p.body.wheel_radius
    out = py(shaft.advance)(VEH, compliant, True, True, 400.0, 100.0, 0.0, kk, T["ratios"][1], 0.97, 0.0, 1500.0,
                            M_EFF, S, P2)
    veh1 = out[0]
    assert veh1.x == pytest.approx(VEH.x + 0.5 * (VEH.v + veh1.v) * p.run.dt, rel=1e-15)
    if compliant:
        ref = shaft.step(True, True, 400.0, 100.0, 0.0, VEH.v, VEH.w_in, VEH.w_e, VEH.twist, kk, T["ratios"][1], 0.97,
                         0.0, 1500.0, M_EFF, np.zeros(L.N_STATS), P2)
        assert (veh1.v, veh1.w_in, veh1.w_e, veh1.twist, veh1.rel) == (ref[0], ref[1], ref[2], ref[9], ref[10])
        assert tuple(out[1:]) == tuple(ref[3:9])
    else:
        ref = driveline.step(True, True, 400.0, 100.0, 0.0, VEH.v, VEH.w_in, VEH.w_e, kk, T["ratios"][1], 0.97, 0.0,
                             1500.0, M_EFF, params(P2))
        assert (veh1.v, veh1.w_in, veh1.w_e) == ref[:3] and tuple(out[1:]) == tuple(ref[3:])
        assert veh1.twist == VEH.twist and veh1.rel == 0.0


def test_battery_limits_and_advance_are_the_rc_steps_of_the_state():
    rc = params(ST.with_params(n_branches=2.0, tau1=10.0, tau2=100.0, hyst_v=0.5, hyst_rate=1e-3).P)
    bs = BatteryState(0.61, 0.75, -1.25, 0.125)
    lim = py(battery_rc.limits)(bs, rc, *BATT)
    assert lim == battery_rc.power_limits(0.61, 0.125 + 0.75 + -1.25, rc, *BATT)
    k = battery_rc.coefficients.py_func(rc)
    S1, S2 = np.zeros(L.N_STATS), np.zeros(L.N_STATS)
    bs1, i_b, u_b, u_r, i_eff, ocv = py(battery_rc.advance)(bs, -30e3, *lim[:3], k, S1, rc, *BATT[:2], *RC)
    want = battery_rc.step(-30e3, *lim[:3], 0.61, 0.75, -1.25, 0.125, k, S2, rc, *BATT[:2], *RC)
    assert (i_b, u_b, u_r, i_eff, bs1.soc, ocv, bs1.v1, bs1.v2, bs1.h) == want
    assert np.array_equal(S1, S2) and bs1.soc < 0.61 and i_b < 0.0  # discharging


def test_driver_motor_mu_and_watch_records():
    accel, brake, ds = py(driver.step)(DriverState(0.5), 10.0, 0.2, 9.0, M_EFF, 20.0, 0.9, 2000.0, p)
    assert accel > 0.0 and brake == 0.0 and ds.i_drv == pytest.approx(0.5 + 1.0 * p.run.dt, rel=1e-15)
    ms = py(motor.step)(MotorState(10.0), 200.0, -300.0, 300.0, 0.5)  # the HCU's command, already within the pack's
    assert ms.t_m == pytest.approx(105.0, rel=1e-15)
    assert py(motor.step)(MotorState(290.0), 500.0, -300.0, 300.0, 0.5).t_m == 300.0  # within the envelope (4)
    mu, mus = py(strategy.equivalence_factor)(MuState(2.0), 0.55, p)
    assert mus.i_mu == pytest.approx(2.0 + (p.hcu.soc_ref - 0.55) * p.run.dt, rel=1e-15)
    assert p.hcu.mu_min <= mu <= p.hcu.mu_max
    S = np.zeros(L.N_STATS)
    ws = py(record.follow)(WatchState(0.25, 0.0), S, 20.0, 15.0, True, True, p)  # 18 km/h behind, a shift ended
    assert ws == WatchState(0.25 + p.run.dt, 5.0 - p.run.dt)
    ws = py(record.follow)(ws, S, 20.0, 19.9, True, False, p)  # back under 1 km/h: catch-up over
    assert ws == WatchState(0.0, 0.0)
    assert math.isfinite(S[L.S_ERR_MAX])
