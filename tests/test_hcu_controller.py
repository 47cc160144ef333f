"""The HCU as one device (hevval/sim/hcu/controller.py): it reads bus signals, it commands set points.

Each test drives the compiled :func:`controller.step` from Python with the signals a bench would put
on the bus, and checks a property the paper's control design states (sections 3.1-3.3), so a
wiring error in the controller (a swapped limit, the wrong gear's ratio, a lost state) fails here
and not only as a changed channel somewhere downstream.
"""

import numpy as np
import pytest

from hevval.sim import layout as L
from hevval.sim.hcu import controller
from hevval.sim.hcu.controller import HcuInput
from hevval.sim.hcu.interface import StrategyMaps
from hevval.sim.hcu.modes import EV, HEV, REGEN
from hevval.sim.hcu.registry import strategy_id
from hevval.sim._records import params
from hevval.sim.simulate import setup
from hevval.sim.states import ENGAGED, LOCK, OPEN

ST = setup()
P = ST.P
p = params.py_func(P)
MAPS = StrategyMaps(**{name: ST.table(name) for name in StrategyMaps._fields})
C_X, C_T = ST.table("c_x"), ST.table("c_t")
WL = strategy_id("wl-ecms")


def _inp(**kw):
    """Cruising in third gear, clutch locked, a healthy pack."""
    w_in = MAPS.ratios[2] * p.driveline.i0 * 10.0 / p.body.wheel_radius
    base = dict(t=100.0, accel=0.3, brake=0.0, v=10.0, v_target=10.0, w_in=w_in, w_e=w_in, a_in=0.0, gear=3,
                amt_state=ENGAGED, cl_state=LOCK, soc=0.6, voc=330.0, r_dis=0.3, r_chg=0.3, p_dis=60e3,
                p_chg=60e3, t_e=200.0, t_m=0.0)
    base.update(kw)
    return HcuInput(**base)


def _step(inp, st=None, sid=WL):
    S = np.zeros(L.N_STATS)
    st = controller.initial_state() if st is None else st
    env = controller.envelope(inp.w_in, MAPS, p)
    return controller.step(st, inp, env, sid, MAPS, C_X, C_T, S, P, p)


def test_the_envelope_is_the_hcu_maps():
    """Full load at max(w, w_idle) and the motor's envelope (4) come from the calibration's tables."""
    w = 150.0
    t_e_max, lo, hi = controller.envelope(w, MAPS, p)
    assert t_e_max == pytest.approx(np.interp(w, MAPS.fl_x, MAPS.fl_max), rel=1e-12)
    assert hi == pytest.approx(np.interp(w, MAPS.ml_x, MAPS.ml_max), rel=1e-12)
    assert lo == pytest.approx(np.interp(w, MAPS.ml_x, MAPS.ml_min), rel=1e-12)
    below_idle = controller.envelope(0.2 * p.engine.w_idle, MAPS, p)[0]
    assert below_idle == pytest.approx(np.interp(p.engine.w_idle, MAPS.fl_x, MAPS.fl_max), rel=1e-12)


def test_demand_is_pedal_times_the_envelope():
    inp = _inp(accel=0.4)
    cmd, _ = _step(inp)
    t_e_max, _lo, hi = controller.envelope(inp.w_in, MAPS, p)
    assert cmd.t_dem == pytest.approx(0.4 * (t_e_max + hi), rel=1e-12)


@pytest.mark.parametrize("p_dis", [0.0, 5e3, 20e3])
def test_motor_never_asked_beyond_the_packs_discharge_limit(p_dis):
    """Whatever the strategy wants, the command to the motor keeps the battery within its power
    limit: the electric power of the commanded torque (the HCU's own power map) <= p_dis, or the
    command is zero (a spinning PM motor's no-load loss is drawn whatever it is asked)."""
    from hevval.sim.plant import motor_power

    inp = _inp(accel=1.0, p_dis=p_dis, cl_state=OPEN, w_e=p.engine.w_idle)  # EV-like: all from the motor
    cmd, _ = _step(inp)
    p_el = motor_power(cmd.t_m, inp.w_in, MAPS.mp_x, MAPS.mp_y, MAPS.mp_z)
    assert cmd.t_m == 0.0 or p_el + p.battery.p_aux <= p_dis * (1 + 1e-6) + 1.0
    assert cmd.t_m > 0.0 if p_dis > 5e3 else True  # a usable limit is used: the motor drives


def test_regeneration_blends_motor_first_then_friction():
    """Braking in gear (section 3.1.2): the motor takes what the pack and its envelope allow, the
    friction brake the rest, and together they give the pedal's demand at the wheels."""
    inp = _inp(accel=0.0, brake=0.3, t_e=0.0)
    cmd, _ = _step(inp)
    assert cmd.mode == REGEN
    i_tot = MAPS.ratios[2] * p.driveline.i0
    e_tot = MAPS.effs[2] * p.driveline.eta0
    demand = 0.3 * p.body.brake_max + p.hcu.coast_regen * i_tot / e_tot
    regen_at_wheels = -cmd.t_m * i_tot / e_tot
    assert cmd.t_m < 0.0
    # the anti-jerk limit may hold the friction brake back on the first step, never the sum beyond the demand
    assert regen_at_wheels + cmd.brake <= demand * (1 + 1e-9)
    lo_b = controller.envelope(inp.w_in, MAPS, p)[1]
    assert cmd.t_m >= lo_b - 1e-9


def test_a_full_pack_takes_no_charge():
    """p_chg = 0 (full pack): the motor brakes at most by its own losses (no power into the pack),
    the friction brake does the rest of the work."""
    from hevval.sim.plant import motor_power

    inp = _inp(accel=0.0, brake=0.3, t_e=0.0, p_chg=0.0)
    cmd, _ = _step(inp)
    full, _ = _step(inp._replace(p_chg=60e3))
    p_el = motor_power(cmd.t_m, inp.w_in, MAPS.mp_x, MAPS.mp_y, MAPS.mp_z)
    assert p_el >= -1.0 and cmd.t_m > full.t_m  # less regeneration than with room in the pack


def test_standstill_launch_gear_and_no_torque():
    """At standstill with the brake pressed the HCU commands no drive torque and keeps first gear."""
    cmd, _ = _step(_inp(accel=0.0, brake=0.5, v=0.0, v_target=0.0, w_in=0.0, w_e=p.engine.w_idle, gear=1,
                        cl_state=OPEN, t_e=0.0))
    assert cmd.gear_cmd == 1 and cmd.t_m <= 0.0 and cmd.t_e == 0.0


def test_state_carries_the_equivalence_factors_integrator():
    """Eq. (31): the PI integrates the SOC error step by step through the returned state."""
    inp = _inp(soc=0.5)
    _cmd, st1 = _step(inp)
    _cmd, st2 = _step(inp._replace(t=inp.t + p.run.dt), st1)
    err = p.hcu.soc_ref - 0.5
    assert st1.mu.i_mu == pytest.approx(err * p.run.dt, rel=1e-12)
    assert st2.mu.i_mu == pytest.approx(2 * err * p.run.dt, rel=1e-12)
    assert st2.last.te_tgt == pytest.approx(_cmd.t_e, abs=0) and st2.last.brake == _cmd.brake


def test_a_shift_starts_from_a_request_outside_regeneration():
    """A strategy's gear request starts phase A (ramp-down) when the interval since the last shift
    has passed; during regeneration it never does (no shift while braking electrically)."""
    fast = _inp(v=25.0, v_target=25.0, accel=0.2,
                w_in=MAPS.ratios[0] * p.driveline.i0 * 25.0 / p.body.wheel_radius, gear=1)
    fast = fast._replace(w_e=fast.w_in)
    cmd, st = _step(fast)
    assert cmd.shift_phase == 1 and cmd.gear_cmd > 1
    cmd_b, _ = _step(fast._replace(accel=0.0, brake=0.4, t_e=0.0))
    assert cmd_b.mode == REGEN and cmd_b.shift_phase == 0 and cmd_b.gear_cmd == 1


def test_synchronisation_torque_stays_within_the_pack():
    """Shift phase B (section 3.2) steers the input shaft with the motor within its envelope (4);
    the command that leaves the HCU is still held to the battery's discharge limit."""
    from hevval.sim._records import ShiftState
    from hevval.sim.plant import motor_power
    from hevval.sim.states import NEUTRAL

    st0 = controller.initial_state()
    # a downshift 3 -> 2 under way: the input shaft must speed up, the motor pushes
    sh = ShiftState(2, 0.1, 99.0, 0.0, 0.0, 120.0, 0.6, 99.5, True, -1e9, 2)
    st = st0._replace(shift=sh)
    inp = _inp(amt_state=NEUTRAL, cl_state=OPEN, w_in=120.0, w_e=p.engine.w_idle, p_dis=3e3, accel=0.5)
    cmd, _ = _step(inp, st)
    assert cmd.shift_phase == 2
    free, _ = _step(inp._replace(p_dis=200e3), st)
    assert free.t_m > cmd.t_m  # the pack's limit is what held it
    p_el = motor_power(cmd.t_m, inp.w_in, MAPS.mp_x, MAPS.mp_y, MAPS.mp_z)
    assert p_el + p.battery.p_aux <= 3e3 + 1.0
