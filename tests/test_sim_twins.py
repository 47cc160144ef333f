"""Compiled twins (hevval.sim.plant) against the model functions (hevval.models) on random inputs."""

import numpy as np
import pytest

from hevval.models import amt, battery, clutch, default_vehicle_dir, engine, load_vehicle, motor, vehicle
from hevval.models.dynamics import first_order_lag
from hevval.sim import plant

VEH = load_vehicle(default_vehicle_dir())
RNG = np.random.default_rng(7)
N = 300


def test_engine_twins():
    e = VEH.engine
    w = RNG.uniform(0.5 * e.idle_speed, 1.1 * e.max_speed, N)
    thr = RNG.uniform(-0.2, 1.2, N)
    tq = RNG.uniform(-150, 1000, N)
    fl = e.full_load
    for k in range(N):
        assert plant.engine_torque(thr[k], w[k], fl.x, fl.y, e.motoring.y) == pytest.approx(
            float(engine.torque(thr[k], w[k], e)), abs=1e-9)
        assert plant.throttle_for_torque(tq[k], w[k], fl.x, fl.y, e.motoring.y) == pytest.approx(
            float(engine.throttle_for_torque(tq[k], w[k], e)), abs=1e-9)
        assert plant.fuel_rate(tq[k], w[k], e.fuel_map.x, e.fuel_map.y, e.fuel_map.z) == pytest.approx(
            float(engine.fuel_rate(tq[k], w[k], e)), rel=1e-12, abs=1e-15)


def test_motor_twins():
    m = VEH.motor
    w = RNG.uniform(-50, 450, N)
    tq = RNG.uniform(-300, 300, N)
    for k in range(N):
        lo, hi = plant.motor_limits(w[k], m.max_torque.x, m.max_torque.y, m.min_torque.y)
        elo, ehi = motor.torque_limits(w[k], m)
        assert (lo, hi) == pytest.approx((float(elo), float(ehi)), abs=1e-9)
        assert plant.motor_power(tq[k], w[k], m.power_map.x, m.power_map.y, m.power_map.z) == pytest.approx(
            float(motor.electric_power(tq[k], w[k], m)), rel=1e-12, abs=1e-9)


def test_battery_twins():
    b = VEH.battery
    soc = RNG.uniform(0.0, 1.0, N)
    p = RNG.uniform(-80e3, 60e3, N)
    for k in range(N):
        assert plant.battery_ocv(soc[k], b.soc, b.ocv) == pytest.approx(float(battery.open_circuit_voltage(soc[k], b)))
        i = plant.battery_current(p[k], soc[k], b.soc, b.ocv, b.r_discharge, b.r_charge)
        assert i == pytest.approx(float(battery.current_from_power(p[k], soc[k], b)), rel=1e-12, abs=1e-9)
        assert plant.battery_resistance(soc[k], i, b.soc, b.r_discharge, b.r_charge) == pytest.approx(
            float(battery.internal_resistance(soc[k], i, b)))


def test_clutch_twins_and_inverse():
    c = VEH.clutch
    x = RNG.uniform(-0.1, 0.9, N)
    for k in range(N):
        cap = plant.clutch_capacity(x[k], c.torque_curve.x, c.torque_curve.y)
        assert cap == pytest.approx(float(clutch.torque_capacity(x[k], c)))
        if 0 < cap < c.torque_curve.y[-1]:
            xi = plant.clutch_position_for_torque(cap, c.torque_curve.x, c.torque_curve.y)
            assert float(clutch.torque_capacity(xi, c)) == pytest.approx(cap, rel=1e-9)


def test_lag_twin():
    u = RNG.uniform(-1, 1, 50)
    dt, tau = 0.01, 0.05
    ref = first_order_lag(u, dt, tau, 0.3)
    y, a = 0.3, np.exp(-dt / tau)
    for k in range(1, 50):
        y = plant.lag(y, u[k - 1], a)
        assert y == pytest.approx(ref[k], abs=1e-12)


def test_driveline_twins():
    a = VEH.amt
    body = VEH.body
    tq = RNG.uniform(-800, 800, N)
    g = RNG.integers(1, a.n_gears + 1, N)
    v = RNG.uniform(-1, 30, N)
    for k in range(N):
        assert plant.through_efficiency(tq[k], a.ratios[g[k] - 1], a.efficiencies[g[k] - 1]) == pytest.approx(
            float(amt.output_torque(tq[k], g[k], a)))
        assert plant.through_efficiency(tq[k], body.final_drive_ratio, body.final_drive_efficiency) == pytest.approx(
            float(vehicle.wheel_torque(tq[k], body)))
        assert plant.road_load(v[k], body.road_load_a, body.road_load_b, body.road_load_c) == pytest.approx(
            float(vehicle.road_load(v[k], body)))


def test_interp2_twins_match_the_map():
    from hevval.models.maps import interp2 as model_interp2

    m = VEH.engine.fuel_map
    m2 = VEH.motor.power_map
    x = RNG.uniform(m.x[0] - 10, m.x[-1] + 10, N)
    y = RNG.uniform(m.y[0] - 10, m.y[-1] + 10, N)
    ref = model_interp2(m.x, m.y, m.z, x, y)
    z2 = m.z * 2.0 + 1.0
    for k in range(N):
        assert plant.interp2(m.x, m.y, m.z, x[k], y[k]) == pytest.approx(ref[k], rel=1e-12, abs=1e-15)
        a, b = plant.interp2_pair(m.x, m.y, m.z, z2, x[k], y[k])
        assert a == pytest.approx(ref[k], rel=1e-12, abs=1e-15) and b == pytest.approx(2 * ref[k] + 1, rel=1e-12)
    xm = RNG.uniform(-10, 450, N)
    ym = RNG.uniform(-300, 300, N)
    refm = model_interp2(m2.x, m2.y, m2.z, xm, ym)
    for k in range(N):
        assert plant.interp2(m2.x, m2.y, m2.z, xm[k], ym[k]) == pytest.approx(refm[k], rel=1e-12, abs=1e-9)


def test_motor_torque_within_power_is_the_feasible_torque_nearest_the_limit():
    """Against a dense search on the map itself (hevval.models.motor.electric_power, numpy):
    the torque nearest t_lim, between 0 and t_lim, whose electric power respects the battery
    limit - including speeds where the map is not monotonic in torque (standstill, all losses)
    and torques beyond the map's axis."""
    from hevval.sim.hcu.coordination import motor_torque_within_power

    m = VEH.motor
    mp = m.power_map
    rng = np.random.default_rng(3)
    for _ in range(400):
        w = float(rng.choice([0.0, rng.uniform(0.0, 450.0)]))
        t_lim = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.0, 1.15 * mp.y.max()))
        limit = float(rng.uniform(-60e3, 60e3))
        got = motor_torque_within_power(t_lim, w, limit, mp.x, mp.y, mp.z)
        t = np.linspace(0.0, t_lim, 20001)
        p = motor.electric_power(t, np.full_like(t, w), m)
        ok = p <= limit if t_lim >= 0 else p >= limit
        want = t[np.flatnonzero(ok).max()] if ok.any() else 0.0
        assert got == pytest.approx(want, abs=abs(t_lim) / 20000 + 1e-9), (w, t_lim, limit)
        if ok.any():
            p_got = motor.electric_power(np.array([got]), np.array([w]), m)[0]
            assert (p_got <= limit + 1e-6) if t_lim >= 0 else (p_got >= limit - 1e-6)
