"""Named parameter and state records of the compiled loop: GENERATED from
:mod:`hevval.sim.spec` by ``python -m hevval.sim.spec``; do not edit."""

from __future__ import annotations

from collections import namedtuple

from hevval.sim._jit import component


RunParams = namedtuple('RunParams', ('dt', 'soc0', 'follow_err', 'follow_time'))
RunParams.__doc__ = """The run's settings:

* ``dt`` [s]: step
* ``soc0`` [-]: initial SOC
* ``follow_err`` [km/h]: tracking error beyond which the cycle counts as not followed
* ``follow_time`` [s]: how long that error may last
"""

BodyParams = namedtuple('BodyParams', ('mass', 'wheel_radius', 'wheel_inertia', 'rl_a', 'rl_b', 'rl_c', 'brake_max'))
BodyParams.__doc__ = """Vehicle body, wheels and brakes, eqs. (24)-(27):

* ``mass`` [kg]: vehicle mass
* ``wheel_radius`` [m]: dynamic wheel radius
* ``wheel_inertia`` [kg m^2]: inertia of all wheels
* ``rl_a`` [N]: road load A
* ``rl_b`` [N s/m]: road load B
* ``rl_c`` [N s^2/m^2]: road load C
* ``brake_max`` [N m]: largest wheel brake torque
"""

DrivelineParams = namedtuple('DrivelineParams', ('i0', 'eta0', 'j_in', 'drv_compliant', 'shaft_k', 'shaft_c', 'shaft_beta'))
DrivelineParams.__doc__ = """Final drive and shafts, eq. (23); the compliant shaft of shaft.py:

* ``i0`` [-]: final-drive ratio
* ``eta0`` [-]: final-drive efficiency
* ``j_in`` [kg m^2]: gearbox input-shaft inertia
* ``drv_compliant`` [-]: 1 the compliant shaft with backlash, 0 rigid shafts
* ``shaft_k`` [N m/rad]: wheel-side stiffness
* ``shaft_c`` [N m s/rad]: wheel-side damping
* ``shaft_beta`` [rad]: half backlash
"""

EngineParams = namedtuple('EngineParams', ('j_e', 'w_idle', 'w_emax', 'lhv', 'thr_tau', 'idle_kp', 'idle_ki', 'spd_kp', 'spd_ki', 'eng_delay'))
EngineParams.__doc__ = """Engine and its ECU, eqs. (1)-(3):

* ``j_e`` [kg m^2]: engine inertia
* ``w_idle`` [rad/s]: idle speed
* ``w_emax`` [rad/s]: largest speed
* ``lhv`` [J/kg]: fuel lower heating value
* ``thr_tau`` [s]: throttle time constant
* ``idle_kp`` [N m s/rad]: idle PI proportional gain (1)
* ``idle_ki`` [N m/rad]: idle PI integral gain (1)
* ``spd_kp`` [N m s/rad]: speed PI proportional gain (1)
* ``spd_ki`` [N m/rad]: speed PI integral gain (1)
* ``eng_delay`` [s]: transport delay from command to crank torque (engine_delay.py)
"""

MotorParams = namedtuple('MotorParams', ('j_m', 'tau_m'))
MotorParams.__doc__ = """PM motor, eqs. (4)-(7):

* ``j_m`` [kg m^2]: rotor inertia
* ``tau_m`` [s]: torque response time constant
"""

BatteryParams = namedtuple('BatteryParams', ('capacity', 'eta_c', 'soc_min', 'soc_max', 'v_min', 'v_max', 'p_aux', 'n_branches', 'tau1', 'tau2', 'hyst_v', 'hyst_rate'))
BatteryParams.__doc__ = """R-int pack, eqs. (8)-(11), with the RC branches and hysteresis of battery_rc.py:

* ``capacity`` [C]: capacity
* ``eta_c`` [-]: coulombic efficiency of charging
* ``soc_min`` [-]: lowest SOC
* ``soc_max`` [-]: highest SOC
* ``v_min`` [V]: lowest terminal voltage
* ``v_max`` [V]: highest terminal voltage
* ``p_aux`` [W]: auxiliary load
* ``n_branches`` [-]: RC branches (0 = R-int)
* ``tau1`` [s]: branch 1 time constant
* ``tau2`` [s]: branch 2 time constant
* ``hyst_v`` [V]: OCV hysteresis amplitude H (0 = off)
* ``hyst_rate`` [1/C]: hysteresis rate kappa
"""

ClutchParams = namedtuple('ClutchParams', ('tau_c', 'gamma', 'w_lock', 'x_max', 'x_kiss', 'cl_slip_gain', 'cl_slip_sat', 'cl_fade', 'cl_fade_onset', 'cl_th_cap', 'cl_th_res', 'cl_t_amb'))
ClutchParams.__doc__ = """Dry clutch, eqs. (12)-(15), and the friction variant of clutch_friction.py:

* ``tau_c`` [s]: actuator time constant (13)
* ``gamma`` [-]: static friction factor (13)
* ``w_lock`` [rad/s]: slip below which it locks
* ``x_max`` [rad]: actuator travel
* ``x_kiss`` [rad]: position a little short of the kiss point
* ``cl_slip_gain`` [-]: friction factor gain at saturation slip
* ``cl_slip_sat`` [rad/s]: saturation slip
* ``cl_fade`` [1/K]: friction fade above the onset
* ``cl_fade_onset`` [degC]: fade onset temperature
* ``cl_th_cap`` [J/K]: facings' thermal capacity
* ``cl_th_res`` [K/W]: facings' thermal resistance to ambient
* ``cl_t_amb`` [degC]: ambient temperature
"""

AmtParams = namedtuple('AmtParams', ('t_dis', 'w_sync', 't_speedtest', 'n_gears'))
AmtParams.__doc__ = """Automated manual transmission, eqs. (16)-(22):

* ``t_dis`` [N m]: input torque below which a gear comes out
* ``w_sync`` [rad/s]: synchronisation window
* ``t_speedtest`` [s]: least speed-testing time
* ``n_gears`` [-]: number of gears
"""

DriverParams = namedtuple('DriverParams', ('drv_kp', 'drv_ki', 'preview', 'smoothing', 'soft_stop_v', 'soft_stop_a', 'regen_pedal'))
DriverParams.__doc__ = """Driver model (driver.py):

* ``drv_kp`` [1/s]: speed PI proportional gain
* ``drv_ki`` [1/s^2]: speed PI integral gain
* ``preview`` [s]: feed-forward preview
* ``smoothing`` [s]: reference smoothing
* ``soft_stop_v`` [m/s]: speed below which the brake eases off
* ``soft_stop_a`` [m/s^2]: deceleration at that speed
* ``regen_pedal`` [-]: accelerator below which a released pedal asks for regeneration
"""

HcuParams = namedtuple('HcuParams', ('ems_strategy', 'mu_star', 'mu_adapt', 'soc_ref_given', 'soc_ref', 'mu_kp', 'mu_ki', 'mu_min', 'mu_max', 'coast_regen', 'mode_dwell', 'dem_hyst', 'ramp_down', 'sync_time', 'ramp_up', 'upshift_clutch_open', 'sync_kp', 'cl_rate', 'cl_window', 'cl_ramp', 'slip_tau', 'shift_interval', 'v_standstill', 'jerk_max', 'accel_max'))
HcuParams.__doc__ = """Hybrid control unit: modes, ECMS (28)-(31), shift and clutch coordination (3.2, 3.3):

* ``ems_strategy`` [-]: energy-management strategy id (hcu/registry.py)
* ``mu_star`` [-]: equivalence factor mu* (31)
* ``mu_adapt`` [-]: 1 adapts mu with the PI (31), 0 holds mu*
* ``soc_ref_given`` [-]: 1 when [hcu] soc_ref is set, else the initial SOC is the target
* ``soc_ref`` [-]: charge-sustaining SOC target (31)
* ``mu_kp`` [-]: mu PI proportional gain (31)
* ``mu_ki`` [1/s]: mu PI integral gain (31)
* ``mu_min`` [-]: lowest mu
* ``mu_max`` [-]: highest mu
* ``coast_regen`` [N m]: motor torque regenerating while coasting
* ``mode_dwell`` [s]: least time in a mode
* ``dem_hyst`` [-]: demand hysteresis of the mode switch
* ``ramp_down`` [s]: gearshift phase 1: torque ramp-down time
* ``sync_time`` [s]: gearshift phase 2: synchronisation time
* ``ramp_up`` [s]: gearshift phase 3: torque ramp-up time
* ``upshift_clutch_open`` [-]: 1 opens the clutch on upshifts
* ``sync_kp`` [N m s/rad]: motor speed-synchronisation gain
* ``cl_rate`` [N m/s]: clutch torque rate of engagement phase B
* ``cl_window`` [rad/s]: slip window of engagement phase A
* ``cl_ramp`` [s]: clutch ramp time of engagement phase C
* ``slip_tau`` [s]: slip time constant of the engagement
* ``shift_interval`` [s]: least time between shifts
* ``v_standstill`` [m/s]: speed below which the bus counts as standing
* ``jerk_max`` [m/s^3]: comfort jerk limit (anti-jerk)
* ``accel_max`` [m/s^2]: largest acceleration
"""

Params = namedtuple('Params', ('run', 'body', 'driveline', 'engine', 'motor', 'battery', 'clutch', 'amt', 'driver', 'hcu'))
Params.__doc__ = """The parameter records, one per component (``p.body.mass``)."""


@component
def params(P):
    """The named record of the flat parameter vector ``P`` (:data:`hevval.sim.layout.PARAMS`)."""
    return Params(
        RunParams(P[0], P[1], P[2], P[3]),
        BodyParams(P[4], P[5], P[6], P[7], P[8], P[9], P[10]),
        DrivelineParams(P[11], P[12], P[13], P[14], P[15], P[16], P[17]),
        EngineParams(P[18], P[19], P[20], P[21], P[22], P[23], P[24], P[25], P[26], P[27]),
        MotorParams(P[28], P[29]),
        BatteryParams(P[30], P[31], P[32], P[33], P[34], P[35], P[36], P[37], P[38], P[39], P[40], P[41]),
        ClutchParams(P[42], P[43], P[44], P[45], P[46], P[47], P[48], P[49], P[50], P[51], P[52], P[53]),
        AmtParams(P[54], P[55], P[56], P[57]),
        DriverParams(P[58], P[59], P[60], P[61], P[62], P[63], P[64]),
        HcuParams(P[65], P[66], P[67], P[68], P[69], P[70], P[71], P[72], P[73], P[74], P[75], P[76], P[77], P[78], P[79], P[80], P[81], P[82], P[83], P[84], P[85], P[86], P[87], P[88], P[89]),
    )


VehicleState = namedtuple('VehicleState', ('v', 'x', 'w_in', 'w_e', 'twist', 'rel'))
VehicleState.__doc__ = """The vehicle and its shafts, eqs. (14)-(27):

* ``v`` (float) [m/s]: vehicle speed
* ``x`` (float) [m]: distance
* ``w_in`` (float) [rad/s]: gearbox input-shaft (motor) speed
* ``w_e`` (float) [rad/s]: engine speed
* ``twist`` (float) [rad]: compliant shaft's twist (shaft.py)
* ``rel`` (float) [rad/s]: compliant shaft's relative speed
"""

EngineState = namedtuple('EngineState', ('thr', 'i_idle', 'i_spd', 'ring_i'))
EngineState.__doc__ = """Throttle lag, ECU integrators and the transport delay's ring index:

* ``thr`` (float) [-]: throttle after its lag
* ``i_idle`` (float) [N m]: idle PI integrator (1)
* ``i_spd`` (float) [N m]: speed PI integrator (1)
* ``ring_i`` (int) [-]: next slot of the delay ring (engine_delay.py)
"""

MotorState = namedtuple('MotorState', ('t_m',))
MotorState.__doc__ = """The torque lag (5):

* ``t_m`` (float) [N m]: motor torque
"""

BatteryState = namedtuple('BatteryState', ('soc', 'v1', 'v2', 'h'))
BatteryState.__doc__ = """Charge and the RC/hysteresis voltages, eqs. (10)-(11), battery_rc.py:

* ``soc`` (float) [-]: state of charge
* ``v1`` (float) [V]: branch 1 voltage
* ``v2`` (float) [V]: branch 2 voltage
* ``h`` (float) [V]: hysteresis voltage
"""

ClutchState = namedtuple('ClutchState', ('state', 'pos', 'temp', 'heat'))
ClutchState.__doc__ = """Fig. 4 state, actuator (13) and facings' temperature (clutch_friction.py):

* ``state`` (int) [-]: OPEN, SLIP or LOCK (states.py)
* ``pos`` (float) [rad]: actuator position
* ``temp`` (float) [degC]: facings' temperature
* ``heat`` (float) [J]: the clutch slip loss booked into the thermal node so far
"""

AmtState = namedtuple('AmtState', ('state', 'gear', 'speedtest_t'))
AmtState.__doc__ = """Fig. 5 state (the commanded gear is the HCU's, ShiftState.gear_cmd):

* ``state`` (int) [-]: ENGAGED, NEUTRAL or SPEED_TEST (states.py)
* ``gear`` (int) [-]: engaged gear (0 in neutral)
* ``speedtest_t`` (float) [s]: time in speed testing
"""

DriverState = namedtuple('DriverState', ('i_drv',))
DriverState.__doc__ = """The driver's PI:

* ``i_drv`` (float) [m]: integral of the speed error
"""

MuState = namedtuple('MuState', ('i_mu',))
MuState.__doc__ = """The equivalence factor's PI adaptation (31):

* ``i_mu`` (float) [s]: integral of the SOC error
"""

SignalsState = namedtuple('SignalsState', ('a_in', 't_gi', 't_e'))
SignalsState.__doc__ = """The last step's plant values the HCU and the state machines read (the loop's one-step delay):

* ``a_in`` (float) [rad/s^2]: input-shaft acceleration
* ``t_gi`` (float) [N m]: gearbox input torque
* ``t_e`` (float) [N m]: engine torque
"""

SetpointsState = namedtuple('SetpointsState', ('te_tgt', 'tm_tgt', 't_sum', 'brake'))
SetpointsState.__doc__ = """The HCU's own last set points, after every limit (hcu/controller.py):

* ``te_tgt`` (float) [N m]: engine torque target
* ``tm_tgt`` (float) [N m]: motor torque target
* ``t_sum`` (float) [N m]: summed torque target after the anti-jerk limit
* ``brake`` (float) [N m]: wheel brake torque commanded
"""

WatchState = namedtuple('WatchState', ('follow_t', 'after_shift'))
WatchState.__doc__ = """The can-not-follow watch (record.py):

* ``follow_t`` (float) [s]: how long the tracking error has been beyond the bound
* ``after_shift`` (float) [s]: catch-up time left after a shift (not judged)
"""

EmsState = namedtuple('EmsState', ('mode', 'mode_t', 'mem0', 'mem1'))
EmsState.__doc__ = """The energy management's memory (hcu/interface.py):

* ``mode`` (int) [-]: the last mode: EV, HEV or REGEN (hcu/modes.py)
* ``mode_t`` (float) [s]: time since the last mode change (dwell)
* ``mem0`` (float) [-]: a number the strategy keeps for itself (e.g. a filtered demand)
* ``mem1`` (float) [-]: another (e.g. a gear held by hysteresis)
"""

ShiftState = namedtuple('ShiftState', ('phase', 'tau', 't_start', 'te0', 'tm0', 'sync_w0', 'sync_dur', 'sync_t_start', 'clutch_open', 'last_t', 'gear_cmd'))
ShiftState.__doc__ = """The gearshift coordination, section 3.2 (hcu/gearshift.py):

* ``phase`` (int) [-]: 0 none, 1-3 = A-C
* ``tau`` (float) [s]: time in the phase
* ``t_start`` (float) [s]: start of the shift
* ``te0`` (float) [N m]: engine torque phase A ramps from
* ``tm0`` (float) [N m]: motor torque phase A ramps from
* ``sync_w0`` (float) [rad/s]: the synchronisation's start speed
* ``sync_dur`` (float) [s]: the synchronisation's duration
* ``sync_t_start`` (float) [s]: the synchronisation's start
* ``clutch_open`` (bool) [-]: the clutch is opened for it
* ``last_t`` (float) [s]: end of the last shift
* ``gear_cmd`` (int) [-]: the commanded gear
"""

EngagementState = namedtuple('EngagementState', ('phase', 'tau', 't_start', 'tc', 'te0', 's0', 'ramp_tc', 'launch'))
EngagementState.__doc__ = """The clutch engagement coordination, section 3.3 (hcu/engagement.py):

* ``phase`` (int) [-]: 0 none, 1-3 = A-C
* ``tau`` (float) [s]: time in the phase
* ``t_start`` (float) [s]: start of the engagement
* ``tc`` (float) [N m]: clutch torque commanded
* ``te0`` (float) [N m]: engine torque phase C starts from
* ``s0`` (float) [rad/s]: slip reference
* ``ramp_tc`` (float) [N m]: ramped clutch torque
* ``launch`` (bool) [-]: it is a launch
"""


@component
def write_row(o, engine, motor, battery, clutch, amt, vehicle, driver, hcu):
    """Write one recorded row ``o`` (:data:`hevval.sim.layout.RECORD`, SI units) from one tuple per
    subsystem, its channels in RECORD order.  Tuples, not 40 arguments: a call with more than
    30 is compiled as ``f(*args)``, which numba cannot inline."""
    o[0] = engine[0]  # engine.throttle_cmd
    o[1] = engine[1]  # engine.throttle
    o[2] = engine[2]  # engine.speed
    o[3] = engine[3]  # engine.torque
    o[4] = engine[4]  # engine.fuel_rate
    o[5] = engine[5]  # engine.mode
    o[6] = engine[6]  # engine.speed_cmd
    o[7] = motor[0]  # motor.torque_cmd
    o[8] = motor[1]  # motor.torque
    o[9] = motor[2]  # motor.speed
    o[10] = motor[3]  # motor.electric_power
    o[11] = battery[0]  # battery.current
    o[12] = battery[1]  # battery.voltage
    o[13] = battery[2]  # battery.soc
    o[14] = battery[3]  # battery.power
    o[15] = clutch[0]  # clutch.position_cmd
    o[16] = clutch[1]  # clutch.position
    o[17] = clutch[2]  # clutch.speed
    o[18] = clutch[3]  # clutch.state
    o[19] = clutch[4]  # clutch.torque
    o[20] = amt[0]  # amt.gear_cmd
    o[21] = amt[1]  # amt.gear
    o[22] = amt[2]  # amt.state
    o[23] = amt[3]  # amt.input_speed
    o[24] = amt[4]  # amt.output_speed
    o[25] = amt[5]  # amt.output_torque
    o[26] = vehicle[0]  # vehicle.speed
    o[27] = vehicle[1]  # vehicle.brake_torque
    o[28] = vehicle[2]  # vehicle.distance
    o[29] = vehicle[3]  # vehicle.acceleration
    o[30] = driver[0]  # driver.accel_pedal
    o[31] = driver[1]  # driver.brake_pedal
    o[32] = driver[2]  # cycle.speed_ref
    o[33] = hcu[0]  # hcu.demand_torque
    o[34] = hcu[1]  # hcu.engine_torque_target
    o[35] = hcu[2]  # hcu.motor_torque_target
    o[36] = hcu[3]  # hcu.mode
    o[37] = hcu[4]  # hcu.mu
    o[38] = hcu[5]  # hcu.shift_phase
    o[39] = hcu[6]  # hcu.clutch_phase
