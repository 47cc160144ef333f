"""What the loop records: the recorded channels of a step (:data:`hevval.sim.layout.RECORD`),
the speed-tracking statistics and the can-not-follow check."""

from __future__ import annotations

from hevval.sim._jit import component
from hevval.sim._records import WatchState
from hevval.sim.layout import *  # noqa: F403  (index constants)


@component
def track(S, e_kmh, judged):
    """Add a step's speed-tracking error ``e_kmh`` [km/h] to the all-sample statistics, and to
    the judged ones when ``judged`` (outside shifts, their catch-up and full accelerator)."""
    S[S_ERR_SQ_SUM_ALL] += e_kmh * e_kmh
    S[S_ERR_MAX_ALL] = max(S[S_ERR_MAX_ALL], e_kmh)
    if judged:
        S[S_ERR_SQ_SUM] += e_kmh * e_kmh
        S[S_ERR_N] += 1.0
        S[S_ERR_MAX] = max(S[S_ERR_MAX], e_kmh)


@component
def write_row(o, engine, motor, battery, clutch, amt, vehicle, driver, hcu):
    """Write one recorded row ``o`` (:data:`hevval.sim.layout.RECORD`, SI units) from one tuple per
    subsystem, each holding its channels in RECORD order (``driver`` also the cycle's reference).
    Tuples, not 40 arguments: a call with more than 30 is compiled as ``f(*args)``, which numba
    cannot inline."""
    (engine_throttle_cmd, engine_throttle, engine_speed, engine_torque, engine_fuel_rate, engine_mode,
     engine_speed_cmd) = engine
    o[R_ENGINE_THROTTLE_CMD] = engine_throttle_cmd
    o[R_ENGINE_THROTTLE] = engine_throttle
    o[R_ENGINE_SPEED] = engine_speed
    o[R_ENGINE_TORQUE] = engine_torque
    o[R_ENGINE_FUEL_RATE] = engine_fuel_rate
    o[R_ENGINE_MODE] = engine_mode
    o[R_ENGINE_SPEED_CMD] = engine_speed_cmd
    motor_torque_cmd, motor_torque, motor_speed, motor_electric_power = motor
    o[R_MOTOR_TORQUE_CMD] = motor_torque_cmd
    o[R_MOTOR_TORQUE] = motor_torque
    o[R_MOTOR_SPEED] = motor_speed
    o[R_MOTOR_ELECTRIC_POWER] = motor_electric_power
    battery_current, battery_voltage, battery_soc, battery_power = battery
    o[R_BATTERY_CURRENT] = battery_current
    o[R_BATTERY_VOLTAGE] = battery_voltage
    o[R_BATTERY_SOC] = battery_soc
    o[R_BATTERY_POWER] = battery_power
    clutch_position_cmd, clutch_position, clutch_speed, clutch_state, clutch_torque = clutch
    o[R_CLUTCH_POSITION_CMD] = clutch_position_cmd
    o[R_CLUTCH_POSITION] = clutch_position
    o[R_CLUTCH_SPEED] = clutch_speed
    o[R_CLUTCH_STATE] = clutch_state
    o[R_CLUTCH_TORQUE] = clutch_torque
    amt_gear_cmd, amt_gear, amt_state, amt_input_speed, amt_output_speed, amt_output_torque = amt
    o[R_AMT_GEAR_CMD] = amt_gear_cmd
    o[R_AMT_GEAR] = amt_gear
    o[R_AMT_STATE] = amt_state
    o[R_AMT_INPUT_SPEED] = amt_input_speed
    o[R_AMT_OUTPUT_SPEED] = amt_output_speed
    o[R_AMT_OUTPUT_TORQUE] = amt_output_torque
    vehicle_speed, vehicle_brake_torque, vehicle_distance, vehicle_acceleration = vehicle
    o[R_VEHICLE_SPEED] = vehicle_speed
    o[R_VEHICLE_BRAKE_TORQUE] = vehicle_brake_torque
    o[R_VEHICLE_DISTANCE] = vehicle_distance
    o[R_VEHICLE_ACCELERATION] = vehicle_acceleration
    driver_accel_pedal, driver_brake_pedal, cycle_speed_ref = driver
    o[R_DRIVER_ACCEL_PEDAL] = driver_accel_pedal
    o[R_DRIVER_BRAKE_PEDAL] = driver_brake_pedal
    o[R_CYCLE_SPEED_REF] = cycle_speed_ref
    hcu_demand_torque, hcu_engine_torque_target, hcu_motor_torque_target, hcu_mode, hcu_mu, hcu_shift_phase, hcu_clutch_phase = hcu
    o[R_HCU_DEMAND_TORQUE] = hcu_demand_torque
    o[R_HCU_ENGINE_TORQUE_TARGET] = hcu_engine_torque_target
    o[R_HCU_MOTOR_TORQUE_TARGET] = hcu_motor_torque_target
    o[R_HCU_MODE] = hcu_mode
    o[R_HCU_MU] = hcu_mu
    o[R_HCU_SHIFT_PHASE] = hcu_shift_phase
    o[R_HCU_CLUTCH_PHASE] = hcu_clutch_phase


@component
def follow(ws, S, v_cycle, v, judged, shift_done, p):
    """Book a step's tracking error (:func:`track`) and time the lag behind the cycle: returns the
    watch ``ws`` after the step (:class:`~hevval.sim._records.WatchState`: time the vehicle has
    lagged by more than ``follow_error_kmh`` [s], catch-up time left after a shift [s], 5 s from
    the end of a shift, ``shift_done``).  Tracking is judged outside gear shifts and their catch-up (until
    the error is back under 1 km/h) and outside full-accelerator driving (``judged`` False),
    where the error measures the vehicle's power limit, not the model's tracking."""
    e_kmh = abs(v_cycle - v) * 3.6
    after_shift = 5.0 if shift_done else ws.after_shift
    follow_t = ws.follow_t
    track(S, e_kmh, judged and after_shift <= 0.0)
    after_shift -= p.run.dt
    if e_kmh < 1.0:
        after_shift = 0.0
    if (v_cycle - v) * 3.6 > p.run.follow_err:
        follow_t += p.run.dt
    else:
        follow_t = 0.0
    return WatchState(follow_t, after_shift)


@component
def failed(S, k, t, v, v_cycle):
    """Record that the vehicle could not follow the cycle at step ``k`` (time ``t`` [s], speed
    ``v`` against the cycle's ``v_cycle`` [m/s])."""
    S[S_STATUS] = 1.0
    S[S_FAIL_T] = t
    S[S_FAIL_V] = v
    S[S_FAIL_VREF] = v_cycle
    S[S_STEPS_DONE] = k + 1


@component
def finish(S, ke, x, soc, n_steps):
    """Close a completed run: kinetic energy [J], distance [m], SOC and steps done."""
    S[S_KE1] = ke
    S[S_DISTANCE_M] = x
    S[S_SOC_FINAL] = soc
    S[S_STEPS_DONE] = n_steps
