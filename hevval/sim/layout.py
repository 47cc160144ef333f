"""Index layout of the flat arrays shared by the Python side and the compiled loop.

Numba treats these module-level integers as compile-time constants, so the
loop reads ``P[P_MASS]`` as cheaply as a local variable while staying
readable.  ``PARAMS`` (the float parameter vector, from :mod:`hevval.sim.spec`), ``STATS`` (in-loop
accumulators: energy flows, counters, tracking error) and ``RECORD`` (the
output channels, in :mod:`hevval.channels` names) are generated from the
name lists below.
"""

from __future__ import annotations

from hevval.sim.spec import param_names

#: the flat parameter vector's names: the records of :data:`hevval.sim.spec.PARAMETERS`, one after
#: the other (their units and meaning are there)
PARAMS = param_names()

#: the engine transport delay's limits (hevval/sim/engine_delay.py): at most 1 s, and at most this
#: many steps (its ring of N + 1 slots lives on the loop's stack)
ENG_DELAY_MAX_S = 1.0
ENG_DELAY_MAX_STEPS = 4096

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
TABLE_NAMES = tuple(t[0] for t in TABLES)
TABLE_NDIM = tuple(t[1] for t in TABLES)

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


def _const(prefix: str, name: str) -> str:
    return prefix + name.upper().replace(".", "_")


__all__ = ["PARAMS", "STATS", "RECORD", "N_PARAMS", "N_STATS", "N_RECORD", "TABLES", "TABLE_NAMES", "TABLE_NDIM"]
for _i, _n in enumerate(PARAMS):
    globals()[_const("P_", _n)] = _i
    __all__.append(_const("P_", _n))
for _i, _n in enumerate(STATS):
    globals()[_const("S_", _n)] = _i
    __all__.append(_const("S_", _n))
for _i, _n in enumerate(RECORD):
    globals()[_const("R_", _n)] = _i
    __all__.append(_const("R_", _n))
N_PARAMS, N_STATS, N_RECORD = len(PARAMS), len(STATS), len(RECORD)
