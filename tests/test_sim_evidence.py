"""Evidence that can fail: the energy balance and Newton's law on the simulator's own outputs.

Every term of the energy balance comes from the component that makes it (brake work from
the brake force applied, road work from the road load, engine loss from the fuel map minus
the engine's shaft work), so a bug in the dynamics no longer reappears as brake energy:
``test_balance_opens_for_a_dynamics_bug`` runs the loop in plain Python with twice the
road load injected into the vehicle's acceleration and sees the balance open.
"""

import numpy as np
import pytest

from hevval.models import default_vehicle_dir, load_vehicle
from hevval.models.vehicle import acceleration, rotating_mass_factor
from hevval.sim import layout as L
from hevval.sim import clutch, driveline, loop, shaft
from hevval.sim.cycles import load_cycle
from hevval.sim.reference import reference
from hevval.sim.simulate import energy_balance, setup, simulate

BODY = load_vehicle(default_vehicle_dir()).body


@pytest.mark.parametrize("cycle", ["ctcbc", "hwfet"])
def test_newton_on_recorded_channels(cycle):
    """delta m dV/dt = F_t - T_b / r - F_road (26) with the gearbox output torque, the brake torque
    and the acceleration the simulator recorded, evaluated by :func:`hevval.models.vehicle.acceleration`
    at the step's starting speed V_k+1 - a dt (explicit Euler), wheels only in delta (the output
    torque already carries the inertia upstream, (27)).  Standstill samples are left out (the
    brake holds whatever the powertrain gives, with no motion).  The brake torque is never
    negative (before the brake was booked as Newton's remainder, it pushed in the stopping steps)."""
    r = simulate(cycle, mu=2.6)
    run = r.run
    dt = 0.01
    a = run["vehicle.acceleration"]
    v = run["vehicle.speed"]
    v0 = v - a * dt
    # moving; the step in which the vehicle comes to rest is left out (Euler's step is clipped
    # at V = 0 and static friction, not (26), decides the forces)
    moving = v > 1e-9
    # and the step the clutch locks: the lock's plastic impact moves V after the road load of
    # the step was evaluated (booked consistently in the energy balance, but not at V_k+1 - a dt)
    cl = run["clutch.state"]
    moving[1:] &= ~((cl[1:] == 2) & (cl[:-1] != 2))
    assert moving.mean() > 0.7
    a_model = acceleration(run["amt.output_torque"], run["vehicle.brake_torque"], v0, rotating_mass_factor(BODY),
                           BODY)
    scale = np.max(np.abs(a[moving]))
    assert np.max(np.abs(a_model - a)[moving]) < 1e-9 * max(scale, 1.0)
    assert np.all(run["vehicle.brake_torque"] >= 0.0)


def _python_loop(monkeypatch, road_factor: float):
    """Run ECE-15 through ``run_loop`` as plain Python (its helpers stay compiled), with the
    vehicle's dynamics seeing ``road_factor`` times the road load; returns the accumulators."""
    # the clutch and driveline components as plain Python too, so that a patched solve reaches them
    monkeypatch.setattr(driveline, "step", getattr(driveline.step, "py_func", driveline.step))
    monkeypatch.setattr(shaft, "advance", getattr(shaft.advance, "py_func", shaft.advance))
    monkeypatch.setattr(clutch, "state_step", getattr(clutch.state_step, "py_func", clutch.state_step))
    monkeypatch.setattr(clutch, "advance", getattr(clutch.advance, "py_func", clutch.advance))
    if road_factor != 1.0:
        orig = driveline.solve_engaged

        def solve(t_src, j_up, k, eta_g, eta0, f_b, f_rl, m_eff):
            return orig(t_src, j_up, k, eta_g, eta0, f_b, road_factor * f_rl, m_eff)

        monkeypatch.setattr(driveline, "solve_engaged", solve)
        monkeypatch.setattr(clutch, "solve_engaged", solve)
    st = setup()
    st = st.with_params(mu_star=2.6)
    cyc = load_cycle("ece15")
    dt = st.P[L.P_DT]
    n = int(round(cyc.duration / dt)) + 1
    cyc_v, ref_v, ref_a = reference(cyc.t, cyc.v, dt, n, float(st.P[L.P_PREVIEW]), float(st.P[L.P_SMOOTHING]))
    rec = np.empty((1, L.N_RECORD))
    S = np.zeros(L.N_STATS)
    loop.run_loop.py_func(st.P, *st.arrays, cyc_v, ref_v, ref_a, n, n + 1, rec, S)
    assert S[L.S_STATUS] == 0
    return S


def test_balance_opens_for_a_dynamics_bug(monkeypatch):
    good = _python_loop(monkeypatch, 1.0)
    _, res_good, rel_good = energy_balance(good)
    assert abs(rel_good) < 1e-6
    bad = _python_loop(monkeypatch, 2.0)
    flows, res_bad, rel_bad = energy_balance(bad)
    # the road work the dynamics took but nobody booked: of the order of the booked road work
    assert abs(res_bad) > 0.3 * flows["road_load"]
    assert abs(rel_bad) > 0.01
