"""Physics that must hold for the closed-loop simulator (issue 3)."""

import numpy as np
import pytest

from hevval.core.channels import CHANNELS, DISCRETE
from hevval.models.params import RPM
from hevval.sim.cycles import SHIPPED
from hevval.sim.simulate import SOC_TOLERANCE, energy_balance, simulate


@pytest.fixture(scope="module")
def ece():
    return simulate("ece15", mu=2.6)


@pytest.fixture(scope="module")
def ctcbc():
    return simulate("ctcbc", mu="auto")


def test_every_canonical_channel(ece):
    assert ece.run.missing(CHANNELS) == []
    assert ece.run.rate == pytest.approx(100.0)
    for name in CHANNELS:
        assert np.all(np.isfinite(ece.run[name])), name


def test_energy_balance_closes(ece, ctcbc):
    for res in (ece, ctcbc):
        s = res.summary
        assert abs(s.balance_relative) < 0.005
        e = s.energy
        # every flow that the balance claims to account for is really there
        for k in ("fuel_chemical", "engine_loss", "motor_inverter_loss", "battery_ohmic_loss", "gearbox_loss",
                  "final_drive_loss", "brake", "road_load", "clutch_slip_loss"):
            assert e[k] > 0, k
        # and no loss is ever negative (the discrete snaps of locking and synchronising dissipate)
        for k in ("clutch_slip_loss", "synchroniser_loss", "battery_coulombic_loss", "brake"):
            assert e[k] >= 0, k


def test_energy_flows_match_the_channels(ece):
    """The in-loop accumulators agree with the recorded channels (rectangle rule at 100 Hz)."""
    run, e, dt = ece.run, ece.summary.energy, 0.01
    from hevval.models import default_vehicle_dir, load_vehicle

    lhv = load_vehicle(default_vehicle_dir()).engine.fuel_lhv
    assert np.sum(run["engine.fuel_rate"]) * dt * lhv == pytest.approx(e["fuel_chemical"], rel=1e-9)
    assert np.sum(run["motor.electric_power"]) * dt == pytest.approx(
        e["motor_inverter_loss"] + ece.stats[list(__import__("hevval.sim.layout", fromlist=["x"]).STATS).index("e_motor_mech")],
        rel=1e-9)
    v = run["vehicle.speed"]
    # road-load work by the channels: F(v_k) * v_mid
    from hevval.models.vehicle import road_load
    body = load_vehicle(default_vehicle_dir()).body
    v_next = np.append(v[1:], v[-1])
    assert np.sum(road_load(v, body) * 0.5 * (v + v_next)) * dt == pytest.approx(e["road_load"], rel=2e-3)


def test_balance_detects_a_missing_loss(ece):
    """Dropping one loss from the sinks opens the balance by more than the tolerance."""
    s = ece.stats.copy()
    from hevval.sim import layout as L

    s[L.S_E_GEAR_LOSS] = 0.0
    _, _, rel = energy_balance(s)
    assert abs(rel) > 0.005


@pytest.mark.parametrize("name", list(SHIPPED))
def test_tracking_and_charge_sustaining(name):
    res = simulate(name, mu="auto", record=False)
    s = res.summary
    assert s.rms_error_kmh < 1.0
    assert s.max_error_kmh < 3.0
    assert abs(s.soc_final - s.soc0) <= SOC_TOLERANCE
    assert abs(s.balance_relative) < 0.005
    assert s.n_shifts > 0 and s.n_engagements > 0


def test_fuel_plausible_on_ctcbc(ctcbc):
    # the paper: 27.6 L/100 km simulated for its 15 t bus; a hybrid city bus runs 20-40
    assert 18.0 < ctcbc.summary.fuel_l_per_100km < 40.0
    assert 18.0 < ctcbc.summary.fuel_l_per_100km_soc_corrected < 40.0


def _events(run, channel):
    ph = run[channel]
    starts = np.flatnonzero((ph[1:] > 0) & (ph[:-1] == 0)) + 1
    out = []
    for s in starts:
        rest = np.flatnonzero(ph[s:] == 0)
        if rest.size:
            out.append((s, s + rest[0]))
    return out


def test_gearshift_and_synchronisation_durations(ctcbc):
    run = ctcbc.run
    dt = run.t[1] - run.t[0]
    moving = [(a, b) for a, b in _events(run, "hcu.shift_phase") if run["vehicle.speed"][a] > 3.0]
    assert len(moving) > 20
    durs = np.array([(b - a) * dt for a, b in moving])
    syncs = np.array([np.sum(run["hcu.shift_phase"][a:b] == 2) * dt for a, b in moving])
    assert 1.2 < np.median(durs) < 3.0  # about 2 s
    assert 0.4 < np.median(syncs) < 0.9  # about 0.6 s
    # the AMT is in neutral or speed testing only inside phase B and its end, and the input
    # shaft is synchronised within the window when the gear engages
    for a, b in moving:
        st = run["amt.state"][a:b]
        assert np.all(st[run["hcu.shift_phase"][a:b] == 1][:-2] == 0)
        k = a + np.flatnonzero(run["amt.gear"][a:b] > 0)[-1]
        j = a + np.flatnonzero(st != 0)[-1] + 1
        w_out = run["amt.output_speed"][j]
        from hevval.models import default_vehicle_dir, load_vehicle
        ratios = load_vehicle(default_vehicle_dir()).amt.ratios
        g = int(run["amt.gear"][j])
        assert abs(run["amt.input_speed"][j] - ratios[g - 1] * w_out) < 20 * RPM + 1e-6
        assert k >= j


def test_launch_engagement_takes_a_few_seconds(ctcbc):
    s = ctcbc.summary
    assert s.n_launches >= 5
    assert 1.0 < s.mean_launch_s < 6.0
    run = ctcbc.run
    # phases run A -> B -> C in order
    for a, b in _events(run, "hcu.clutch_phase"):
        seq = run["hcu.clutch_phase"][a:b]
        assert np.all(np.diff(seq) >= 0)


def test_no_torque_step_at_amt_output_during_shifts(ctcbc):
    """Inside a gearshift the output torque changes no faster than the torque ramps allow
    (phase A/C: the input torque ramps over ramp_down/ramp_up; phase B: neutral, no torque)."""
    from hevval.models import default_vehicle_dir, load_vehicle

    veh = load_vehicle(default_vehicle_dir())
    run = ctcbc.run
    dt = run.t[1] - run.t[0]
    t_in_max = float(veh.engine.full_load.y.max() + veh.motor.max_torque.y.max())
    ramp = min(veh.raw["hcu"]["ramp_down_time_s"], veh.raw["hcu"]["ramp_up_time_s"])
    ph = run["hcu.shift_phase"]
    to = run["amt.output_torque"]
    g = np.maximum(run["amt.gear"], 1).astype(int)
    # moving samples only: a vehicle braked to a halt within one step stops its input shaft at
    # once, and that inertia torque is the stop, not the coordination
    v = run["vehicle.speed"]
    inside = (ph[1:] > 0) & (ph[:-1] > 0) & (v[1:] > 1.0) & (v[:-1] > 1.0)
    step = np.abs(np.diff(to))[inside]
    # the ramp rate, with 50 % for the motor and throttle lags and the clutch capacity
    limit = (veh.amt.ratios[g[1:][inside] - 1] * t_in_max * dt / ramp) * 1.5
    assert np.all(step <= limit)
    # and in neutral the output torque is zero
    assert np.all(to[run["amt.state"] != 0] == 0.0)


def test_output_rate_decimation_keeps_discrete_values():
    res = simulate("ece15", mu=2.6, rate=10)
    run = res.run
    assert run.rate == pytest.approx(10.0)
    for name, ch in CHANNELS.items():
        if ch.kind == DISCRETE:
            v = run[name]
            assert np.all(v == np.round(v)), name
    full = simulate("ece15", mu=2.6).run
    np.testing.assert_array_equal(run["amt.gear"], full["amt.gear"][::10])


def test_soc_and_voltage_limits_respected(ctcbc):
    from hevval.models import default_vehicle_dir, load_vehicle

    b = load_vehicle(default_vehicle_dir()).battery
    run = ctcbc.run
    assert run["battery.soc"].min() >= b.soc_min - 1e-3 and run["battery.soc"].max() <= b.soc_max + 1e-3
    assert run["battery.voltage"].min() >= b.voltage_min - 1.0
    assert run["battery.voltage"].max() <= b.voltage_max + 1.0


def test_soc_correction_sign():
    """Energy left in the pack was paid for with fuel: a run ending above its initial SOC has a
    lower SOC-corrected consumption, and the other way round."""
    hi = simulate("ece15", mu=4.5, adapt=False, record=False).summary
    lo = simulate("ece15", mu=1.5, adapt=False, record=False).summary
    assert hi.soc_final > hi.soc0 and hi.fuel_l_per_100km_soc_corrected < hi.fuel_l_per_100km
    assert lo.soc_final < lo.soc0 and lo.fuel_l_per_100km_soc_corrected > lo.fuel_l_per_100km


def test_clutch_locks_without_a_torque_step(ctcbc):
    """Phase B steers the slip to zero with the engine already following the driveline, so
    the lock adds (almost) no step to the AMT output torque: typically well under the ramp
    limit of one step, and never a full reflected engine-inertia jolt."""
    run = ctcbc.run
    cs, to = run["clutch.state"], run["amt.output_torque"]
    locks = np.flatnonzero((cs[1:] == 2) & (cs[:-1] == 1))
    assert locks.size > 20
    steps = np.array([np.abs(np.diff(to[k - 1:k + 3])).max() for k in locks])
    assert np.median(steps) < 80.0
    assert np.percentile(steps, 90) < 250.0


def test_step_refinement_converges():
    """Halving the step changes the results little: the fixed-step integration is resolved."""
    a = simulate("ece15", mu=2.6, dt=0.01, record=False).summary
    b = simulate("ece15", mu=2.6, dt=0.005, record=False).summary
    assert b.fuel_l_per_100km == pytest.approx(a.fuel_l_per_100km, rel=0.03)
    assert b.distance_km == pytest.approx(a.distance_km, rel=0.005)
    assert abs(b.balance_relative) < 0.005


def test_state_machines_follow_fig4_and_fig5(ctcbc):
    """AMT (Fig. 5): engaged -> neutral -> speed testing (>= the minimum time, inside the window)
    -> engaged; clutch (Fig. 4): open <-> slip <-> lock, never open <-> lock directly."""
    from hevval.models import default_vehicle_dir, load_vehicle

    amt = load_vehicle(default_vehicle_dir()).amt
    run = ctcbc.run
    dt = run.t[1] - run.t[0]
    st = run["amt.state"].astype(int)
    change = np.flatnonzero(np.diff(st) != 0)
    allowed = {(0, 1), (1, 2), (2, 1), (2, 0)}
    assert {(st[k], st[k + 1]) for k in change} <= allowed
    # every engagement is preceded by at least the minimum speed-testing time
    for k in change:
        if (st[k], st[k + 1]) == (2, 0):
            j = k
            while j > 0 and st[j - 1] == 2:
                j -= 1
            assert (k - j + 1) * dt >= amt.min_speed_testing_time - 1e-9
    cs = run["clutch.state"].astype(int)
    pairs = {(cs[k], cs[k + 1]) for k in np.flatnonzero(np.diff(cs) != 0)}
    assert pairs <= {(0, 1), (1, 0), (1, 2), (2, 1)}
    assert {(0, 1), (1, 2), (2, 1)} <= pairs


def test_anti_jerk_limit_keeps_the_ride_within_comfort(ctcbc):
    """The HCU's anti-jerk limit and acceleration cap (docs/simulate.md) are what keep the
    filtered jerk of CTCBC within +-1.5 m/s^3 and the acceleration under 1.5 m/s^2: with
    them switched off the same run leaves both limits."""
    from hevval.validation.drivability_of_run import drivability_of_run
    from hevval.sim.simulate import setup

    on = drivability_of_run(ctcbc.run)
    assert on.events == ()
    assert on.jerk_stats.max < 1.5 and on.jerk_stats.min > -1.5 and on.acceleration_stats.max < 1.5
    off_setup = setup().with_params(jerk_max=0.0, accel_max=0.0)
    off = drivability_of_run(simulate("ctcbc", off_setup, mu=ctcbc.summary.mu_star).run)
    assert max(off.jerk_stats.max, -off.jerk_stats.min) > 2.0
    assert off.acceleration_stats.max > 1.5
    assert any(e.clutch for e in off.events)  # the re-engagements are where it jerks
