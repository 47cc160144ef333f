"""Index layout of the flat arrays shared by the Python side and the compiled loop.

Numba treats these module-level integers as compile-time constants, so the
loop reads ``P[P_MASS]`` as cheaply as a local variable while staying
readable.  ``PARAMS`` (the float parameter vector), ``STATS`` (in-loop
accumulators: energy flows, counters, tracking error) and ``RECORD`` (the
output channels, in :mod:`hevval.channels` names) are generated from the
name lists below.
"""

from __future__ import annotations

PARAMS = (
    "dt", "soc0", "mu_star", "mu_adapt", "soc_ref_given",
    # body / driveline
    "mass", "wheel_radius", "wheel_inertia", "rl_a", "rl_b", "rl_c", "i0", "eta0",
    # engine
    "j_e", "w_idle", "w_emax", "lhv", "thr_tau", "idle_kp", "idle_ki", "spd_kp", "spd_ki",
    # motor
    "j_m", "tau_m",
    # battery
    "capacity", "eta_c", "soc_min", "soc_max", "v_min", "v_max", "p_aux",
    # clutch
    "tau_c", "gamma", "w_lock", "x_max", "x_kiss",
    # amt
    "j_in", "t_dis", "w_sync", "t_speedtest", "n_gears",
    # brake, driver
    "brake_max", "drv_kp", "drv_ki", "preview", "regen_pedal", "follow_err", "follow_time",
    # hcu
    "ems_strategy", "soc_ref", "mu_kp", "mu_ki", "mu_min", "mu_max", "coast_regen", "mode_dwell", "dem_hyst",
    "ramp_down", "sync_time", "ramp_up", "upshift_clutch_open", "sync_kp", "cl_rate", "cl_window", "cl_ramp", "slip_tau",
    "shift_interval", "v_standstill", "jerk_max", "accel_max",
    # driver: reference smoothing [s], soft stop below a speed [m/s] with a deceleration [m/s^2]
    "smoothing", "soft_stop_v", "soft_stop_a",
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


__all__ = ["PARAMS", "STATS", "RECORD", "N_PARAMS", "N_STATS", "N_RECORD"]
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
