"""What the HCU's energy-management strategy sees and what it answers (one step).

The strategy is one component of the compiled loop (:mod:`hevval.sim.loop`):
each step the loop fills an :class:`EmsInput`, hands it with the strategy's
own :class:`EmsState` to :func:`hevval.sim.hcu.strategy.ems_step`, and takes
the set points of the :class:`EmsOutput`.  The loop then applies what every
strategy shares: regenerative-braking blending, the gearshift and clutch
coordination phases (paper section 3.2, 3.3) and the anti-jerk limits, so a
strategy only decides the operating mode, the torque split and the gear.

All three are named tuples of scalars, so numba passes them in registers
(nothing is allocated in the loop).  Units SI; torques at the gearbox input
shaft (engine and motor share it when the clutch is locked, paper Fig. 1),
positive driving; the battery sign convention is that of eq. (10) (current
and power positive charging).

:class:`StrategyMaps` bundles the tables a strategy may read, by name (the
loop builds it once, before the first step).
"""

from __future__ import annotations

from collections import namedtuple

from hevval.sim._records import EmsState  # the strategy's memory (hevval/sim/spec.py STATES)

#: Inputs of one step.
#:
#: * ``t_dem`` [N m]: the driver's demand at the gearbox input, accelerator x (T_e,max + T_m,max);
#: * ``accel`` [0..1]: accelerator pedal; ``v`` [m/s]: vehicle speed;
#: * ``w_in`` [rad/s]: input-shaft (motor) speed; ``gear``: engaged gear 1..N, 0 in neutral;
#: * ``soc`` [-]; ``mu`` [-]: the equivalence factor after the online adaptation (31);
#: * ``t_e_max`` [N m]: engine full load at max(w_in, w_idle);
#: * ``t_m_lo``, ``t_m_hi`` [N m]: motor limits within the envelope (4) and the battery's power limits;
#: * ``p_dis``, ``p_chg`` [W]: the battery's discharge / charge power limits (>= 0 when usable);
#: * ``voc`` [V], ``r_dis``, ``r_chg`` [ohm]: the pack's (8)-(9) at this SOC;
#: * ``dt`` [s]: the step.
EmsInput = namedtuple("EmsInput", ["t_dem", "accel", "v", "w_in", "gear", "soc", "mu", "t_e_max",
                                   "t_m_lo", "t_m_hi", "p_dis", "p_chg", "voc", "r_dis", "r_chg", "dt"])

#: Answer of one step.
#:
#: * ``mode``: EV, HEV or REGEN (:mod:`hevval.sim.hcu.modes`);
#: * ``t_e``, ``t_m`` [N m]: engine and motor torque targets (used in EV and HEV; in REGEN the
#:   loop's brake blending sets the motor target);
#: * ``gear``: the gear the strategy asks for (the loop shifts only outside the shift interval,
#:   the gearshift phases and regeneration, and never to a gear that would stall the engine).
EmsOutput = namedtuple("EmsOutput", ["mode", "t_e", "t_m", "gear"])

#: The strategy's memory from step to step.
#:
#: * ``mode``: the last mode; ``mode_t`` [s]: time since the last EV/HEV/REGEN change (dwell);
#: * ``mem0``, ``mem1``: two numbers a strategy may keep for itself (e.g. a filtered demand,
#:   a gear held by hysteresis); WL-ECMS leaves them at zero.

#: The tables a strategy may read (the vehicle's maps, :func:`hevval.sim.simulate._build`):
#: engine full load / motoring over ``fl_x`` [rad/s], fuel map over (``fm_x`` speed, ``fm_y``
#: torque) [kg/s]; motor limits over ``ml_x`` and electric power map over (``mp_x``, ``mp_y``) [W];
#: gear ratios and efficiencies; the WL-ECMS tables over (``e_mu``, ``e_w``); the shift lines.
StrategyMaps = namedtuple("StrategyMaps", ["fl_x", "fl_max", "fl_mot", "fm_x", "fm_y", "fm_z",
                                           "ml_x", "ml_max", "ml_min", "mp_x", "mp_y", "mp_z",
                                           "ratios", "effs", "e_mu", "e_w", "e_tdem", "e_tmh",
                                           "sh_p", "sh_up", "sh_dn"])


def initial_state(mode: int = 0) -> tuple:
    """The state a run starts from (EV, no dwell elapsed)."""
    return EmsState(mode, 0.0, 0.0, 0.0)
