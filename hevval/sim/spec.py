"""The simulator's one spec: every parameter and every state of the compiled loop, by component.

Everything the compiled code is laid out by comes from here:

* :data:`PARAMETERS`: the parameter records, one per component.  Their concatenation is the
  flat float vector ``P`` the Python side fills by name (:data:`hevval.sim.layout.PARAMS`,
  ``P[P_MASS]``); inside the loop it becomes the named record ``p = params(P)`` and every
  component reads ``p.body.mass``;
* :data:`STATES`: the state records, one per component, each the state its step function
  takes and returns (the loop keeps one of each and nothing else across steps);
* :data:`TABLES`, the loop's tables in its argument order; :data:`STATS`, the accumulators;
  :data:`RECORD`, the recorded channels (:mod:`hevval.sim.layout` makes their index
  constants);
* the compiled signature of the loop, JIT and ahead of time (:func:`loop_signature`);
* the recorded row's writer ``write_row``, one tuple per subsystem (:data:`RECORD_GROUPS`).

The records, their builder and the row writer are Python source generated from this spec into
:mod:`hevval.sim._records` (``python -m hevval.sim.spec`` rewrites it; a test fails when the
file and the spec differ), because numba caches compiled code per source file: records made
at import time with ``exec`` could not be cached.

Units are SI; each field's unit is its second entry.
"""

from __future__ import annotations

from pathlib import Path

#: (record, what it is, ((field, unit, meaning), ...)); the flat vector P is their concatenation
PARAMETERS = (
    ("run", "the run's settings", (
        ("dt", "s", "step"),
        ("soc0", "-", "initial SOC"),
        ("follow_err", "km/h", "tracking error beyond which the cycle counts as not followed"),
        ("follow_time", "s", "how long that error may last"),
    )),
    ("body", "vehicle body, wheels and brakes, eqs. (24)-(27)", (
        ("mass", "kg", "vehicle mass"),
        ("wheel_radius", "m", "dynamic wheel radius"),
        ("wheel_inertia", "kg m^2", "inertia of all wheels"),
        ("rl_a", "N", "road load A"),
        ("rl_b", "N s/m", "road load B"),
        ("rl_c", "N s^2/m^2", "road load C"),
        ("brake_max", "N m", "largest wheel brake torque"),
    )),
    ("driveline", "final drive and shafts, eq. (23); the compliant shaft of shaft.py", (
        ("i0", "-", "final-drive ratio"),
        ("eta0", "-", "final-drive efficiency"),
        ("j_in", "kg m^2", "gearbox input-shaft inertia"),
        ("drv_compliant", "-", "1 the compliant shaft with backlash, 0 rigid shafts"),
        ("shaft_k", "N m/rad", "wheel-side stiffness"),
        ("shaft_c", "N m s/rad", "wheel-side damping"),
        ("shaft_beta", "rad", "half backlash"),
    )),
    ("engine", "engine and its ECU, eqs. (1)-(3)", (
        ("j_e", "kg m^2", "engine inertia"),
        ("w_idle", "rad/s", "idle speed"),
        ("w_emax", "rad/s", "largest speed"),
        ("lhv", "J/kg", "fuel lower heating value"),
        ("thr_tau", "s", "throttle time constant"),
        ("idle_kp", "N m s/rad", "idle PI proportional gain (1)"),
        ("idle_ki", "N m/rad", "idle PI integral gain (1)"),
        ("spd_kp", "N m s/rad", "speed PI proportional gain (1)"),
        ("spd_ki", "N m/rad", "speed PI integral gain (1)"),
        ("eng_delay", "s", "transport delay from command to crank torque (engine_delay.py)"),
    )),
    ("motor", "PM motor, eqs. (4)-(7)", (
        ("j_m", "kg m^2", "rotor inertia"),
        ("tau_m", "s", "torque response time constant"),
    )),
    ("battery", "R-int pack, eqs. (8)-(11), with the RC branches and hysteresis of battery_rc.py", (
        ("capacity", "C", "capacity"),
        ("eta_c", "-", "coulombic efficiency of charging"),
        ("soc_min", "-", "lowest SOC"),
        ("soc_max", "-", "highest SOC"),
        ("v_min", "V", "lowest terminal voltage"),
        ("v_max", "V", "highest terminal voltage"),
        ("p_aux", "W", "auxiliary load"),
        ("n_branches", "-", "RC branches (0 = R-int)"),
        ("tau1", "s", "branch 1 time constant"),
        ("tau2", "s", "branch 2 time constant"),
        ("hyst_v", "V", "OCV hysteresis amplitude H (0 = off)"),
        ("hyst_rate", "1/C", "hysteresis rate kappa"),
    )),
    ("clutch", "dry clutch, eqs. (12)-(15), and the friction variant of clutch_friction.py", (
        ("tau_c", "s", "actuator time constant (13)"),
        ("gamma", "-", "static friction factor (13)"),
        ("w_lock", "rad/s", "slip below which it locks"),
        ("x_max", "rad", "actuator travel"),
        ("x_kiss", "rad", "position a little short of the kiss point"),
        ("cl_slip_gain", "-", "friction factor gain at saturation slip"),
        ("cl_slip_sat", "rad/s", "saturation slip"),
        ("cl_fade", "1/K", "friction fade above the onset"),
        ("cl_fade_onset", "degC", "fade onset temperature"),
        ("cl_th_cap", "J/K", "facings' thermal capacity"),
        ("cl_th_res", "K/W", "facings' thermal resistance to ambient"),
        ("cl_t_amb", "degC", "ambient temperature"),
    )),
    ("amt", "automated manual transmission, eqs. (16)-(22)", (
        ("t_dis", "N m", "input torque below which a gear comes out"),
        ("w_sync", "rad/s", "synchronisation window"),
        ("t_speedtest", "s", "least speed-testing time"),
        ("n_gears", "-", "number of gears"),
    )),
    ("driver", "driver model (driver.py)", (
        ("drv_kp", "1/s", "speed PI proportional gain"),
        ("drv_ki", "1/s^2", "speed PI integral gain"),
        ("preview", "s", "feed-forward preview"),
        ("smoothing", "s", "reference smoothing"),
        ("soft_stop_v", "m/s", "speed below which the brake eases off"),
        ("soft_stop_a", "m/s^2", "deceleration at that speed"),
        ("regen_pedal", "-", "accelerator below which a released pedal asks for regeneration"),
    )),
    ("hcu", "hybrid control unit: modes, ECMS (28)-(31), shift and clutch coordination (3.2, 3.3)", (
        ("ems_strategy", "-", "energy-management strategy id (hcu/registry.py)"),
        ("mu_star", "-", "equivalence factor mu* (31)"),
        ("mu_adapt", "-", "1 adapts mu with the PI (31), 0 holds mu*"),
        ("soc_ref_given", "-", "1 when [hcu] soc_ref is set, else the initial SOC is the target"),
        ("soc_ref", "-", "charge-sustaining SOC target (31)"),
        ("mu_kp", "-", "mu PI proportional gain (31)"),
        ("mu_ki", "1/s", "mu PI integral gain (31)"),
        ("mu_min", "-", "lowest mu"),
        ("mu_max", "-", "highest mu"),
        ("coast_regen", "N m", "motor torque regenerating while coasting"),
        ("mode_dwell", "s", "least time in a mode"),
        ("dem_hyst", "-", "demand hysteresis of the mode switch"),
        ("ramp_down", "s", "gearshift phase 1: torque ramp-down time"),
        ("sync_time", "s", "gearshift phase 2: synchronisation time"),
        ("ramp_up", "s", "gearshift phase 3: torque ramp-up time"),
        ("upshift_clutch_open", "-", "1 opens the clutch on upshifts"),
        ("sync_kp", "N m s/rad", "motor speed-synchronisation gain"),
        ("cl_rate", "N m/s", "clutch torque rate of engagement phase B"),
        ("cl_window", "rad/s", "slip window of engagement phase A"),
        ("cl_ramp", "s", "clutch ramp time of engagement phase C"),
        ("slip_tau", "s", "slip time constant of the engagement"),
        ("shift_interval", "s", "least time between shifts"),
        ("v_standstill", "m/s", "speed below which the bus counts as standing"),
        ("jerk_max", "m/s^3", "comfort jerk limit (anti-jerk)"),
        ("accel_max", "m/s^2", "largest acceleration"),
    )),
)

#: (record, what it is, ((field, type, unit, meaning), ...)): the state each component's step
#: function takes and returns; type "f8" (float) or "i8" (integer)
STATES = (
    ("vehicle", "the vehicle and its shafts, eqs. (14)-(27)", (
        ("v", "f8", "m/s", "vehicle speed"),
        ("x", "f8", "m", "distance"),
        ("w_in", "f8", "rad/s", "gearbox input-shaft (motor) speed"),
        ("w_e", "f8", "rad/s", "engine speed"),
        ("twist", "f8", "rad", "compliant shaft's twist (shaft.py)"),
        ("rel", "f8", "rad/s", "compliant shaft's relative speed"),
    )),
    ("engine", "throttle lag, ECU integrators and the transport delay's ring index", (
        ("thr", "f8", "-", "throttle after its lag"),
        ("i_idle", "f8", "N m", "idle PI integrator (1)"),
        ("i_spd", "f8", "N m", "speed PI integrator (1)"),
        ("ring_i", "i8", "-", "next slot of the delay ring (engine_delay.py)"),
    )),
    ("motor", "the torque lag (5)", (
        ("t_m", "f8", "N m", "motor torque"),
    )),
    ("battery", "charge and the RC/hysteresis voltages, eqs. (10)-(11), battery_rc.py", (
        ("soc", "f8", "-", "state of charge"),
        ("v1", "f8", "V", "branch 1 voltage"),
        ("v2", "f8", "V", "branch 2 voltage"),
        ("h", "f8", "V", "hysteresis voltage"),
    )),
    ("clutch", "Fig. 4 state, actuator (13) and facings' temperature (clutch_friction.py)", (
        ("state", "i8", "-", "OPEN, SLIP or LOCK (states.py)"),
        ("pos", "f8", "rad", "actuator position"),
        ("temp", "f8", "degC", "facings' temperature"),
        ("heat", "f8", "J", "the clutch slip loss booked into the thermal node so far"),
    )),
    ("amt", "Fig. 5 state (the commanded gear is the HCU's, ShiftState.gear_cmd)", (
        ("state", "i8", "-", "ENGAGED, NEUTRAL or SPEED_TEST (states.py)"),
        ("gear", "i8", "-", "engaged gear (0 in neutral)"),
        ("speedtest_t", "f8", "s", "time in speed testing"),
    )),
    ("driver", "the driver's PI", (
        ("i_drv", "f8", "m", "integral of the speed error"),
    )),
    ("mu", "the equivalence factor's PI adaptation (31)", (
        ("i_mu", "f8", "s", "integral of the SOC error"),
    )),
    ("signals", "the last step's plant values the HCU and the state machines read (the loop's one-step delay)", (
        ("a_in", "f8", "rad/s^2", "input-shaft acceleration"),
        ("t_gi", "f8", "N m", "gearbox input torque"),
        ("t_e", "f8", "N m", "engine torque"),
    )),
    ("setpoints", "the HCU's own last set points, after every limit (hcu/controller.py)", (
        ("te_tgt", "f8", "N m", "engine torque target"),
        ("tm_tgt", "f8", "N m", "motor torque target"),
        ("t_sum", "f8", "N m", "summed torque target after the anti-jerk limit"),
        ("brake", "f8", "N m", "wheel brake torque commanded"),
    )),
    ("watch", "the can-not-follow watch (record.py)", (
        ("follow_t", "f8", "s", "how long the tracking error has been beyond the bound"),
        ("after_shift", "f8", "s", "catch-up time left after a shift (not judged)"),
    )),
    ("ems", "the energy management's memory (hcu/interface.py)", (
        ("mode", "i8", "-", "the last mode: EV, HEV or REGEN (hcu/modes.py)"),
        ("mode_t", "f8", "s", "time since the last mode change (dwell)"),
        ("mem0", "f8", "-", "a number the strategy keeps for itself (e.g. a filtered demand)"),
        ("mem1", "f8", "-", "another (e.g. a gear held by hysteresis)"),
    )),
    ("shift", "the gearshift coordination, section 3.2 (hcu/gearshift.py)", (
        ("phase", "i8", "-", "0 none, 1-3 = A-C"),
        ("tau", "f8", "s", "time in the phase"),
        ("t_start", "f8", "s", "start of the shift"),
        ("te0", "f8", "N m", "engine torque phase A ramps from"),
        ("tm0", "f8", "N m", "motor torque phase A ramps from"),
        ("sync_w0", "f8", "rad/s", "the synchronisation's start speed"),
        ("sync_dur", "f8", "s", "the synchronisation's duration"),
        ("sync_t_start", "f8", "s", "the synchronisation's start"),
        ("clutch_open", "b1", "-", "the clutch is opened for it"),
        ("last_t", "f8", "s", "end of the last shift"),
        ("gear_cmd", "i8", "-", "the commanded gear"),
    )),
    ("engagement", "the clutch engagement coordination, section 3.3 (hcu/engagement.py)", (
        ("phase", "i8", "-", "0 none, 1-3 = A-C"),
        ("tau", "f8", "s", "time in the phase"),
        ("t_start", "f8", "s", "start of the engagement"),
        ("tc", "f8", "N m", "clutch torque commanded"),
        ("te0", "f8", "N m", "engine torque phase C starts from"),
        ("s0", "f8", "rad/s", "slip reference"),
        ("ramp_tc", "f8", "N m", "ramped clutch torque"),
        ("launch", "b1", "-", "it is a launch"),
    )),
)

#: the tables the loop takes after the parameter vector, in its argument order: (name, ndim, what).
#: :class:`hevval.sim.simulate.SimSetup` holds them in this order and fills them by name, the
#: ahead-of-time signature is made from the dimensions, and a test holds ``run_loop``'s argument
#: names to these, so no table is placed by position anywhere else.
TABLES = (
    ("fl_x", 1, "engine full-load / motoring speed axis [rad/s]"),
    ("fl_max", 1, "engine full-load torque [N m]"),
    ("fl_mot", 1, "engine motoring (drag) torque [N m]"),
    ("fm_x", 1, "fuel-map speed axis [rad/s]"),
    ("fm_y", 1, "fuel-map torque axis [N m]"),
    ("fm_z", 2, "fuel rate [kg/s] over (speed, torque), eq. (3)"),
    ("ml_x", 1, "motor limit speed axis [rad/s]"),
    ("ml_max", 1, "motor maximum torque [N m], eq. (4)"),
    ("ml_min", 1, "motor minimum (generating) torque [N m]"),
    ("mp_x", 1, "motor power-map speed axis [rad/s]"),
    ("mp_y", 1, "motor power-map torque axis [N m]"),
    ("mp_z", 2, "motor electric power [W] over (speed, torque), eq. (6)"),
    ("b_soc", 1, "battery SOC axis [-]"),
    ("b_ocv", 1, "battery open-circuit voltage [V], eq. (8)"),
    ("b_rd", 1, "battery discharge resistance [ohm], eq. (9)"),
    ("b_rc", 1, "battery charge resistance [ohm], eq. (9)"),
    ("c_x", 1, "clutch position axis [rad]"),
    ("c_t", 1, "clutch torque capacity [N m], eq. (13)"),
    ("ratios", 1, "gear ratios, first gear first [-]"),
    ("effs", 1, "gear efficiencies [-], eq. (16)"),
    ("e_mu", 1, "WL-ECMS table mu axis [-]"),
    ("e_w", 1, "WL-ECMS table speed axis [rad/s]"),
    ("e_tdem", 2, "WL-ECMS EV threshold T*_dem(mu, w) [N m], eq. (30)"),
    ("e_tmh", 2, "WL-ECMS HEV motor torque T*_m,HEV(mu, w) [N m], eq. (30)"),
    ("sh_p", 1, "shift-map pedal axis [-]"),
    ("sh_up", 1, "upshift input speed [rad/s]"),
    ("sh_dn", 1, "downshift input speed [rad/s]"),
    ("rc_soc", 1, "battery RC-branch SOC axis [-] (battery_rc.py)"),
    ("rc_r1c", 1, "branch 1 charge resistance R_1 [ohm] (zero without the branch)"),
    ("rc_r1d", 1, "branch 1 discharge resistance R_1 [ohm]"),
    ("rc_r2c", 1, "branch 2 charge resistance R_2 [ohm] (zero without the branch)"),
    ("rc_r2d", 1, "branch 2 discharge resistance R_2 [ohm]"),
)

STATS = (
    # energy [J]
    "e_fuel", "e_engine_shaft", "e_clutch_loss", "e_motor_el", "e_motor_mech", "e_batt_terminal",
    "e_batt_ohmic", "e_batt_coulombic", "e_batt_chem", "e_gear_loss", "e_fd_loss", "e_brake", "e_road",
    "e_sync_loss", "e_aux", "e_wheel",
    "ke0", "ke1",
    # fuel, distance, counters
    "fuel_kg", "distance_m", "n_shifts", "n_engagements", "soc_final",
    "err_sq_sum", "err_n", "err_max", "err_sq_sum_all", "err_max_all",
    "shift_time_sum", "sync_time_sum", "engage_time_sum", "launch_time_sum", "n_launches",
    # failure report
    "status", "fail_t", "fail_v", "fail_vref", "steps_done",
    # compliant driveline (hevval/sim/shaft.py) [J]: the spring's potential-energy change, the damper's loss,
    # the numerical loss of the steps that advance the twist with the end-of-step speed
    "e_shaft_pe", "e_shaft_damp", "e_shaft_num",
    # RC battery (battery_rc.py) [J]: branch resistor losses, energy in the branch capacitors now
    # (sum C_k v_k^2 / 2), what the steps' changes of C_k = tau_k / R_k(SOC, sign I) put into them,
    # hysteresis h I (net dissipative)
    "e_batt_rc_loss", "e_batt_rc_store", "e_batt_rc_switch", "e_batt_hyst",
    # true-plant clutch friction (issue 12 item 7, hevval/sim/clutch_friction.py): the facings'
    # temperature [degC], its maximum and its value at the end
    "clutch_temp_max", "clutch_temp_final",
)

RECORD = (
    "engine.throttle_cmd", "engine.throttle", "engine.speed", "engine.torque", "engine.fuel_rate",
    "engine.mode", "engine.speed_cmd",
    "motor.torque_cmd", "motor.torque", "motor.speed", "motor.electric_power",
    "battery.current", "battery.voltage", "battery.soc", "battery.power",
    "clutch.position_cmd", "clutch.position", "clutch.speed", "clutch.state", "clutch.torque",
    "amt.gear_cmd", "amt.gear", "amt.state", "amt.input_speed", "amt.output_speed", "amt.output_torque",
    "vehicle.speed", "vehicle.brake_torque", "vehicle.distance", "vehicle.acceleration",
    "driver.accel_pedal", "driver.brake_pedal", "cycle.speed_ref",
    "hcu.demand_torque", "hcu.engine_torque_target", "hcu.motor_torque_target", "hcu.mode", "hcu.mu",
    "hcu.shift_phase", "hcu.clutch_phase",
)

#: the recorded row's subsystems, in RECORD order: the tuple each is written from
#: (``write_row``); a channel belongs to the first whose prefix it has
RECORD_GROUPS = (("engine", ("engine.",)), ("motor", ("motor.",)), ("battery", ("battery.",)),
                 ("clutch", ("clutch.",)), ("amt", ("amt.",)), ("vehicle", ("vehicle.",)),
                 ("driver", ("driver.", "cycle.")), ("hcu", ("hcu.",)))

STATE_TYPES = {"f8": "float", "i8": "int", "b1": "bool"}


def _camel(name: str) -> str:
    return "".join(w.capitalize() for w in name.split("_"))


def param_names() -> tuple[str, ...]:
    """The flat vector's names, record by record: the field names (the Python side fills
    ``P[P_MASS]`` and ``with_params(mass=...)`` with the same names the loop reads as
    ``p.body.mass``; a name is unique across records)."""
    return tuple(f for _rec, _doc, fields in PARAMETERS for f, _u, _m in fields)


def generate() -> str:
    """The source of :mod:`hevval.sim._records`."""
    out = ['"""Named parameter and state records of the compiled loop: GENERATED from',
           ':mod:`hevval.sim.spec` by ``python -m hevval.sim.spec``; do not edit."""', "",
           "from __future__ import annotations", "", "from collections import namedtuple", "",
           "from hevval.sim._jit import component", ""]
    for rec, doc, fields in PARAMETERS:
        cls = _camel(rec) + "Params"
        out += ["", f"{cls} = namedtuple({cls!r}, {tuple(f for f, _u, _m in fields)!r})",
                f'{cls}.__doc__ = """{doc[0].upper() + doc[1:]}:', ""]
        out += [f"* ``{f}`` [{u}]: {m}" for f, u, m in fields]
        out += ['"""']
    recs = tuple(rec for rec, _d, _f in PARAMETERS)
    out += ["", f"Params = namedtuple('Params', {recs!r})",
            'Params.__doc__ = """The parameter records, one per component (``p.body.mass``)."""', ""]
    out += ["", "@component", "def params(P):",
            '    """The named record of the flat parameter vector ``P`` (:data:`hevval.sim.layout.PARAMS`)."""',
            "    return Params("]
    i = 0
    for rec, _doc, fields in PARAMETERS:
        vals = []
        for _f in fields:
            vals.append(f"P[{i}]")
            i += 1
        out.append(f"        {_camel(rec)}Params({', '.join(vals)}),")
    out += ["    )", ""]
    for rec, doc, fields in STATES:
        cls = _camel(rec) + "State"
        out += ["", f"{cls} = namedtuple({cls!r}, {tuple(f[0] for f in fields)!r})",
                f'{cls}.__doc__ = """{doc[0].upper() + doc[1:]}:', ""]
        out += [f"* ``{f}`` ({STATE_TYPES[t]}) [{u}]: {m}" for f, t, u, m in fields]
        out += ['"""']
    out += _write_row()
    return "\n".join(out) + "\n"


def record_groups() -> list[tuple[str, list[str]]]:
    """(subsystem, its channels) in RECORD order; each subsystem's channels are contiguous."""
    groups: list[tuple[str, list[str]]] = []
    for ch in RECORD:
        g = next(name for name, prefixes in RECORD_GROUPS if ch.startswith(prefixes))
        if not groups or groups[-1][0] != g:
            if any(g == name for name, _ in groups):
                raise ValueError(f"RECORD: the {g} channels are not contiguous ({ch})")
            groups.append((g, []))
        groups[-1][1].append(ch)
    return groups


def _write_row() -> list[str]:
    groups = record_groups()
    out = ["", "", "@component", f"def write_row(o, {', '.join(g for g, _c in groups)}):",
           '    """Write one recorded row ``o`` (:data:`hevval.sim.layout.RECORD`, SI units) from one tuple per',
           "    subsystem, its channels in RECORD order.  Tuples, not 40 arguments: a call with more than",
           '    30 is compiled as ``f(*args)``, which numba cannot inline."""']
    col = 0
    for g, chans in groups:
        for i, ch in enumerate(chans):
            out.append(f"    o[{col}] = {g}[{i}]  # {ch}")
            col += 1
    return out


RECORDS_FILE = Path(__file__).with_name("_records.py")


def loop_signature() -> str:
    """The compiled loop's signature (numba's syntax), JIT and ahead of time: the parameter
    vector, the tables (:data:`hevval.sim.layout.TABLES`, C-contiguous float64), the three
    per-step cycle arrays, the step count and decimation, the record and the accumulators."""
    arr = {1: "f8[::1]", 2: "f8[:, ::1]"}
    args = ["f8[::1]"] + [arr[n] for _name, n, _what in TABLES] + ["f8[::1]"] * 3 + ["i8", "i8", "f8[:, ::1]", "f8[::1]"]
    return "i8(" + ", ".join(args) + ")"


if __name__ == "__main__":
    RECORDS_FILE.write_text(generate(), encoding="utf-8")
    print(f"wrote {RECORDS_FILE}")
