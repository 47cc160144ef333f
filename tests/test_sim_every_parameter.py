"""Every parameter of the simulator's spec, perturbed, moves a result the way physics says.

Issue 12 item 6: "a test per parameter".  Every field of :data:`hevval.sim.spec.PARAMETERS` is
here, in one of three tables, and a new parameter fails :func:`test_every_parameter_is_claimed`
until it is put in one:

* :data:`RUNS`: perturb it, run a cycle, and the named result must move by more than 0.1 % in
  the stated direction (the claim and its physical reason written beside it);
* :data:`COMPONENT`: the effect is the component's own equation, checked one step at a time;
* :data:`ELSEWHERE`: a closed-form test in another file holds it (the test must exist) or it has
  no monotone effect, with the reason.

The claims were written from the physics first; four of them first failed against the runs and
were not bent to pass: the ECU's integral gains and the reference smoothing act through a
transient the cycle averages hide (moved to :data:`COMPONENT`), the mode dwell and demand
hysteresis only matter where the demand hovers at the EV threshold (HWFET, not the urban cycles:
every urban mode change is forced by the pedal or the motor's limit).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hevval.core.errors import HevvalInputError
from hevval.sim import engine
from hevval.sim import layout as L
from hevval.sim import spec
from hevval.sim._records import params
from hevval.sim.hcu.modes import ENGINE_ONLY, EV, HEV, REGEN
from hevval.sim.reference import reference
from hevval.sim.simulate import setup, simulate

BASE = setup()
MU = 2.6


def _ev_hev_changes(res):
    m = res.run["hcu.mode"]
    hev = (m == HEV) | (m == ENGINE_ONLY)
    ev = m == EV
    return int(np.sum(ev[:-1] & hev[1:]) + np.sum(hev[:-1] & ev[1:]))


def _lag(res, cmd, out):
    return float(np.mean(np.abs(res.run[cmd] - res.run[out])))


#: result name -> function of a SimResult
OBSERVE = {
    "fuel": lambda r: r.summary.fuel_l_per_100km_soc_corrected,
    "soc_final": lambda r: r.summary.soc_final,
    "soc_drift": lambda r: abs(r.summary.soc_final - r.summary.soc0),
    "rms_error": lambda r: r.summary.rms_error_kmh,
    "input_speed": lambda r: float(np.mean(r.run["amt.input_speed"])),
    "braking_pedal": lambda r: float(np.mean(r.run["driver.brake_pedal"][(r.run["vehicle.speed"] > 1.0)
                                                                          & (r.run["driver.brake_pedal"] > 0)])),
    "pedal_near_stop": lambda r: float(np.mean(r.run["driver.brake_pedal"][(r.run["vehicle.speed"] > 0.2)
                                                                            & (r.run["vehicle.speed"] < 1.5)])),
    "sync_loss": lambda r: r.summary.energy["synchroniser_loss"],
    "clutch_loss": lambda r: r.summary.energy["clutch_slip_loss"],
    "shaft_damper_loss": lambda r: r.summary.energy["shaft_damper_loss"],
    "fuel_energy_per_kg": lambda r: r.summary.energy["fuel_chemical"] / r.summary.fuel_kg,
    "throttle_lag": lambda r: _lag(r, "engine.throttle_cmd", "engine.throttle"),
    "motor_lag": lambda r: _lag(r, "motor.torque_cmd", "motor.torque"),
    "clutch_lag": lambda r: _lag(r, "clutch.position_cmd", "clutch.position"),
    "sync_time": lambda r: r.summary.mean_sync_s,
    "shift_time": lambda r: r.summary.mean_shift_s,
    "engagement_time": lambda r: r.summary.mean_engagement_s,
    "launch_time": lambda r: r.summary.mean_launch_s,
    "n_shifts": lambda r: r.summary.n_shifts,
    "n_engagements": lambda r: r.summary.n_engagements,
    "regen_samples": lambda r: int(np.sum(r.run["hcu.mode"] == REGEN)),
    "regen_energy": lambda r: float(-np.sum(np.minimum(r.run["motor.electric_power"], 0.0))),
    "ev_hev_changes": _ev_hev_changes,
    "max_acceleration": lambda r: float(np.max(r.run["vehicle.acceleration"])),
    "clutch_torque_rate_b": lambda r: float(np.mean(np.abs(np.diff(r.run["clutch.torque"]))[
        r.run["hcu.clutch_phase"][1:] == 2])),
}

COMPLIANT = dict(drv_compliant=1.0, shaft_k=450e3, shaft_c=7e3, shaft_beta=0.026)

#: parameter -> (new value from the old, result, +1 / -1, cycle, mu, extra parameters, why)
RUNS = {
    "soc0": (lambda x: x + 0.05, "soc_final", +1, "ece15", MU, {}, "charge-sustaining from a higher start ends higher"),
    "mass": (lambda x: 1.2 * x, "fuel", +1, "ece15", MU, {}, "more inertial and rolling work"),
    "wheel_radius": (lambda x: 1.1 * x, "input_speed", -1, "ece15", MU, {}, "w_in = i_g i_0 V / r"),
    "wheel_inertia": (lambda x: 5 * x, "fuel", +1, "ece15", MU, {}, "more kinetic energy braked away, eq. (27)"),
    "rl_a": (lambda x: 1.5 * x, "fuel", +1, "ece15", MU, {}, "more road work, eq. (25)"),
    "rl_b": (lambda x: x + 20.0, "fuel", +1, "ece15", MU, {}, "more road work"),
    "rl_c": (lambda x: 1.5 * x, "fuel", +1, "ece15", MU, {}, "more road work"),
    "brake_max": (lambda x: 1.5 * x, "braking_pedal", -1, "ece15", MU, {}, "the same braking force is less pedal"),
    "i0": (lambda x: 1.1 * x, "input_speed", +1, "ece15", MU, {}, "w_in = i_g i_0 V / r"),
    "eta0": (lambda x: 0.9, "fuel", +1, "ece15", MU, {}, "more final-drive loss, eq. (23)"),
    "j_in": (lambda x: 3 * x, "sync_loss", +1, "ece15", MU, {}, "the synchroniser's impact with more inertia"),
    "drv_compliant": (lambda x: 1.0, "shaft_damper_loss", +1, "ece15", MU, dict(COMPLIANT, drv_compliant=0.0),
                      "the compliant shaft rings and damps; the rigid one has no damper"),
    "shaft_beta": (lambda x: 2 * x, "shaft_damper_loss", +1, "ece15", MU, COMPLIANT,
                   "a wider gap, harder clunks for the damper"),
    "shaft_k": (lambda x: 2 * x, "shaft_damper_loss", -1, "ece15", MU, COMPLIANT,
                "a stiffer shaft twists and rings less under the same torques"),
    "shaft_c": (lambda x: 2 * x, "shaft_damper_loss", +1, "ece15", MU, COMPLIANT,
                "below critical damping the damper takes more of each oscillation"),
    "j_e": (lambda x: 2 * x, "clutch_loss", +1, "ece15", MU, {}, "more engine inertia to synchronise by slip"),
    "w_idle": (lambda x: 1.15 * x, "fuel", +1, "ece15", MU, {}, "a faster idle burns more"),
    "lhv": (lambda x: 1.1 * x, "fuel_energy_per_kg", +1, "ece15", MU, {}, "the fuel's energy is LHV times its mass"),
    "thr_tau": (lambda x: 4 * x, "throttle_lag", +1, "ece15", MU, {}, "a slower throttle lags its command more"),
    "j_m": (lambda x: 3 * x, "sync_loss", +1, "ece15", MU, {}, "the synchroniser's impact with more inertia"),
    "tau_m": (lambda x: 4 * x, "motor_lag", +1, "ece15", MU, {}, "a slower current loop lags its command more, (5)"),
    "capacity": (lambda x: 2 * x, "soc_drift", -1, "ctcbc", MU, {}, "the same charge is a smaller SOC swing"),
    "eta_c": (lambda x: 0.95 * x, "soc_final", -1, "ece15", MU, {}, "less of the charging current is stored, (11)"),
    "p_aux": (lambda x: x + 5000.0, "fuel", +1, "ece15", MU, {}, "the auxiliaries are paid with fuel"),
    "tau_c": (lambda x: 3 * x, "clutch_lag", +1, "ece15", MU, {}, "a slower actuator lags its command more, (13)"),
    "w_lock": (lambda x: 3 * x, "clutch_loss", -1, "ece15", MU, {}, "locking at a larger slip ends the slipping sooner"),
    "t_dis": (lambda x: 3 * x, "shift_time", -1, "ece15", MU, {}, "the gear comes out earlier in the ramp-down"),
    "w_sync": (lambda x: 2 * x, "sync_time", -1, "ece15", MU, {}, "a wider window is reached sooner, Fig. 5"),
    "t_speedtest": (lambda x: 3 * x, "sync_time", +1, "ece15", MU, {}, "speed testing lasts longer, Fig. 5"),
    "drv_kp": (lambda x: 2 * x, "rms_error", -1, "ece15", MU, {}, "a stiffer driver tracks closer"),
    "drv_ki": (lambda x: 2 * x, "rms_error", -1, "ece15", MU, {}, "the integral removes the lag on long slopes"),
    "preview": (lambda x: 2 * x, "rms_error", +1, "ece15", MU, {},
                "the driver aims that far ahead of the cycle, so it leads the cycle by more"),
    "soft_stop_v": (lambda x: 1.5 * x, "pedal_near_stop", -1, "ece15", MU, {},
                    "easing off from a higher speed: less brake just before rest"),
    "soft_stop_a": (lambda x: 1.5 * x, "pedal_near_stop", +1, "ece15", MU, {},
                    "a harder allowed deceleration near rest: more brake"),
    "regen_pedal": (lambda x: 5 * x, "regen_samples", +1, "ece15", MU, {},
                    "a released pedal counts as a regeneration request up to a higher travel"),
    "mu_adapt": (lambda x: 0.0, "soc_drift", +1, "ctcbc", MU, {}, "without the PI (31) the SOC drifts further"),
    "soc_ref": (lambda x: x + 0.05, "soc_final", +1, "ece15", MU, dict(soc_ref_given=1.0),
                "the PI (31) steers the charge towards its target"),
    "soc_ref_given": (lambda x: 1.0, "soc_final", +1, "ece15", MU, dict(soc_ref=0.65),
                      "with the flag the target 0.65 is used instead of the initial 0.6"),
    "mu_kp": (lambda x: 3 * x, "soc_drift", -1, "ece15", MU, {}, "a stiffer PI (31) holds the SOC closer"),
    "mu_ki": (lambda x: 10 * x, "soc_drift", -1, "ctcbc", MU, {}, "the integral removes the remaining drift"),
    "mu_min": (lambda x: 2.95, "soc_final", +1, "ece15", 3.0, {},
               "the PI may not price electric energy below 2.95: less of it is spent"),
    "mu_max": (lambda x: MU, "soc_final", -1, "ece15", MU, {},
               "the PI may not raise the price above mu*: more electric energy is spent"),
    "coast_regen": (lambda x: 2 * x + 50.0, "regen_energy", +1, "ece15", MU, {}, "more torque regenerated coasting"),
    "mode_dwell": (lambda x: 10.0, "ev_hev_changes", -1, "hwfet", MU, {}, "a mode is held longer before a change"),
    "dem_hyst": (lambda x: 0.5, "ev_hev_changes", -1, "hwfet", MU, {}, "a wider band around the EV threshold"),
    "ramp_down": (lambda x: 2 * x, "shift_time", +1, "ece15", MU, {}, "phase A of 3.2 lasts longer"),
    "sync_time": (lambda x: 2 * x, "sync_time", +1, "ece15", MU, {}, "phase B of 3.2 lasts longer"),
    "ramp_up": (lambda x: 2 * x, "shift_time", +1, "ece15", MU, {}, "phase C of 3.2 lasts longer"),
    "upshift_clutch_open": (lambda x: 1.0 - x, "n_engagements", -1, "ece15", MU, {},
                            "upshifts without opening the clutch need no engagement after them"),
    "sync_kp": (lambda x: 3 * x, "sync_loss", -1, "ece15", MU, {},
                "the motor brings the input shaft closer to the target: a smaller synchroniser impact"),
    "cl_rate": (lambda x: 2 * x, "clutch_torque_rate_b", +1, "ece15", MU, {},
                "phase B of 3.3 raises the clutch torque faster"),
    "cl_ramp": (lambda x: 2 * x, "engagement_time", +1, "ece15", MU, {}, "phase C of 3.3 lasts longer"),
    "slip_tau": (lambda x: 2 * x, "launch_time", +1, "ece15", MU, {}, "the launch's slip decays more slowly"),
    "shift_interval": (lambda x: 3 * x + 2.0, "n_shifts", -1, "ece15", MU, {}, "fewer shifts may follow each other"),
    "v_standstill": (lambda x: 20 / 3.6, "n_shifts", -1, "ece15", MU, {},
                     "below it the HCU holds first gear: fewer shifts through the low gears"),
    "jerk_max": (lambda x: 0.5 * x, "max_acceleration", -1, "ece15", MU, {},
                 "the anti-jerk limit lets the acceleration rise more slowly"),
    "accel_max": (lambda x: 0.7 * x, "max_acceleration", -1, "ece15", MU, {}, "the cap itself"),
}

#: parameter -> why the component-level test below holds it
COMPONENT = {
    "idle_kp": "the ECU's idle torque is K_p (w_idle - w_e) + integral, eq. (1)",
    "idle_ki": "the idle integrator moves by K_i (w_idle - w_e) dt per step, eq. (1)",
    "spd_kp": "the speed-control torque is feed-forward + K_p (w_ref - w_e) + integral, eq. (1)",
    "spd_ki": "the speed integrator moves by K_i (w_ref - w_e) dt per step, eq. (1)",
    "smoothing": "a longer smoothing of the reference gives a smaller largest feed-forward acceleration",
    "follow_err": "a tighter bound makes the same run a can-not-follow",
    "follow_time": "a shorter allowance makes the same run a can-not-follow",
}

#: parameter -> the test that holds it (a closed form or reference elsewhere) or why it has no
#: monotone effect
ELSEWHERE = {
    "dt": "tests/test_sim_physics.py::test_step_refinement_converges (numerical: results converge)",
    "gamma": "tests/test_sim_compliant_driveline.py::test_clutch_decides_on_the_upstream_body_loaded_by_the_shaft",
    "eng_delay": "tests/test_sim_engine_delay.py::test_a_throttle_step_is_answered_exactly_n_steps_later",
    "n_branches": "tests/test_sim_battery_rc.py::test_an_rc2_vehicle_sags_more_than_rint_in_a_long_discharge",
    "tau1": "tests/test_sim_battery_rc.py::test_constant_current_pulse_against_the_closed_form",
    "tau2": "tests/test_sim_battery_rc.py::test_constant_current_pulse_against_the_closed_form",
    "hyst_v": "tests/test_sim_battery_rc.py::test_hysteresis_goes_to_plus_h_charging_and_minus_h_discharging_at_the_closed_form_rate",
    "hyst_rate": "tests/test_sim_battery_rc.py::test_hysteresis_goes_to_plus_h_charging_and_minus_h_discharging_at_the_closed_form_rate",
    "soc_min": "tests/test_sim_components.py::test_battery_limits_close_outside_the_soc_window",
    "soc_max": "tests/test_sim_components.py::test_battery_limits_close_outside_the_soc_window",
    "v_min": "tests/test_sim_components.py::test_battery_discharge_limit_where_v_min_binds",
    "v_max": "tests/test_sim_components.py::test_battery_limits_are_the_voltage_bounds",
    "cl_slip_gain": "tests/test_sim_clutch_friction.py::test_the_factor_is_the_formula_in_slip_and_temperature",
    "cl_slip_sat": "tests/test_sim_clutch_friction.py::test_the_factor_is_the_formula_in_slip_and_temperature",
    "cl_fade": "tests/test_sim_clutch_friction.py::test_a_hot_clutch_transmits_less_at_the_same_position",
    "cl_fade_onset": "tests/test_sim_clutch_friction.py::test_the_factor_is_the_formula_in_slip_and_temperature",
    "cl_th_cap": "tests/test_sim_clutch_friction.py::test_the_thermal_node_under_constant_power_is_the_closed_form_exponential",
    "cl_th_res": "tests/test_sim_clutch_friction.py::test_the_thermal_node_under_constant_power_is_the_closed_form_exponential",
    "cl_t_amb": "tests/test_sim_clutch_friction.py::test_the_thermal_node_under_constant_power_is_the_closed_form_exponential",
    "mu_star": "tests/test_sim_directions.py::test_higher_equivalence_factor_ends_with_more_charge (simulate's mu)",
    "ems_strategy": "tests/test_sim_strategy.py (each strategy id against its own reference)",
    "n_gears": "no direction: the length of the ratio table (structure, not a value)",
    "x_kiss": "no direction: derived from the capacity curve by the setup, not a vehicle.toml key",
    "x_max": "no direction: the 'closed' command; the capacity comes from the curve, which saturates before it",
    "w_emax": "no direction on the shipped cycles: a table bound (full-load lookup, the shift map's 0.95 w_emax "
              "ceiling), not a governor, and the shift lines keep the engine below it",
    "cl_window": "no measurable direction: the slip enters phase A's window well before it ends (< 0.1 % on "
                 "ECE-15 and CTCBC at twice the window)",
}


def test_every_parameter_is_claimed():
    names = set(spec.param_names())
    claimed = [set(RUNS), set(COMPONENT), set(ELSEWHERE)]
    assert set().union(*claimed) == names, sorted(names - set().union(*claimed))
    assert sum(len(c) for c in claimed) == len(names)  # each in one table only


@pytest.mark.parametrize("name", sorted(n for n, why in ELSEWHERE.items() if why.startswith("tests/")))
def test_the_elsewhere_tests_exist(name):
    ref = ELSEWHERE[name].split()[0]
    path, _, test = ref.partition("::")
    src = open(path, encoding="utf-8").read()
    assert not test or f"def {test}(" in src, ref


_nominal: dict = {}


def _run(cycle, mu, st=BASE, **kw):
    if kw:
        st = st.with_params(**kw)
    return simulate(cycle, st, mu=mu)


@pytest.mark.parametrize("name", sorted(RUNS))
def test_direction_in_a_run(name):
    new, result, sign, cycle, mu, extra, why = RUNS[name]
    f = OBSERVE[result]
    key = (cycle, mu, tuple(sorted(extra.items())))
    if key not in _nominal:
        _nominal[key] = _run(cycle, mu, **extra)
    base_res = _nominal[key]
    st = BASE.with_params(**extra) if extra else BASE
    old = st.P[L.PARAMS.index(name)]
    if name == "soc0":  # the run's initial SOC is simulate's argument
        res = simulate(cycle, st, mu=mu, soc0=new(old))
    else:
        res = _run(cycle, mu, st, **{name: new(old)})
    before, after = f(base_res), f(res)
    assert math.isfinite(before) and math.isfinite(after)
    change = (after - before) / max(abs(before), 1e-12)
    assert sign * change > 1e-3, f"{name} {old:g} -> {new(old):g}: {result} {before:.6g} -> {after:.6g} ({why})"


def _ecu(**kw):
    p = params(BASE.with_params(**kw).P)
    return lambda *a: engine.ecu.py_func(*a, p, BASE.table("fl_x"), BASE.table("fl_max"), BASE.table("fl_mot"))


@pytest.mark.parametrize("gain", ["idle_kp", "idle_ki", "spd_kp", "spd_ki"])
def test_ecu_gains_are_eq_1(gain):
    """One ECU step, clutch open, 10 rad/s below the reference: the integrator moves by
    K_i e dt and the commanded torque (throttle) grows with K_p and with the integrator."""
    speed = gain.startswith("spd")
    w_idle = BASE.P[L.P_W_IDLE]
    w_ref, w_e = (150.0, 140.0) if speed else (w_idle, w_idle - 10.0)
    old = BASE.P[L.PARAMS.index(gain)]
    outs = []
    for value in (old, 2 * old):
        ecu = _ecu(**{gain: value})
        outs.append(ecu(speed, False, w_e, w_ref, 0.0, 0.0, 900.0, w_idle, 5.0, 7.0))
    (thr0, _m0, ii0, is0, _r0), (thr1, _m1, ii1, is1, _r1) = outs
    dt = BASE.P[L.P_DT]
    if gain.endswith("ki"):
        start = 7.0 if speed else 5.0
        got = (is0, is1) if speed else (ii0, ii1)
        assert got == (pytest.approx(start + old * 10.0 * dt, rel=1e-12),
                       pytest.approx(start + 2 * old * 10.0 * dt, rel=1e-12))
    else:
        assert thr1 > thr0  # more torque asked for the same error


def test_more_smoothing_a_gentler_reference():
    from hevval.sim.cycles import load_cycle

    cyc = load_cycle("ece15")
    dt = BASE.P[L.P_DT]
    n = int(round(cyc.duration / dt)) + 1
    a = [np.max(np.abs(reference(cyc.t, cyc.v, dt, n, 0.3, s)[2])) for s in (1.0, 2.0, 4.0)]
    assert a[0] > a[1] > a[2] > 0.0


@pytest.mark.parametrize("name,tight", [("follow_err", dict(follow_err=0.3, follow_time=0.2)),
                                        ("follow_time", dict(follow_time=0.01, follow_err=1.0))])
def test_a_tighter_follow_bound_refuses_the_same_run(name, tight):
    simulate("ece15", BASE, mu=MU)  # followed with the reference bus's bounds
    with pytest.raises(HevvalInputError, match="cannot follow"):
        simulate("ece15", BASE.with_params(**tight), mu=MU)
