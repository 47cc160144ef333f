"""Clutch friction varying with slip speed and facing temperature (issue 12 item 7,
hevval/sim/clutch_friction.py), and the facings' one-node thermal model.

References: the closed-form exponential of a first-order thermal node under constant power,
the factor's formula written out independently, the adiabatic limit (stored heat = the booked
clutch loss), and the recorded channels of whole cycles (slipping torque = factor x nominal
capacity at the recorded position and slip).
"""

import math

import numpy as np
import pytest

from hevval.sim import clutch_friction as cf
from hevval.sim import layout as L
from hevval.sim.plant import clutch_capacity
from hevval.sim.simulate import _finish, setup, simulate
from hevval.sim.states import SLIP
from hevval.sim._records import params

DT = 0.01
ST = _finish(setup(), 0.6, DT)
C_X, C_T = ST.table("c_x"), ST.table("c_t")
RPM = math.pi / 30.0


def _P(**kw):
    return ST.with_params(**kw).P


def test_the_thermal_node_under_constant_power_is_the_closed_form_exponential():
    """C dT/dt = P - (T - T_amb) / R from T_amb: T = T_amb + P R (1 - exp(-t / (R C))), exact at
    every step (the discretisation is exact for a power constant over the step)."""
    c, r, amb, p = 12000.0, 0.06, 40.0, 2500.0
    P = _P(cl_th_cap=c, cl_th_res=r, cl_t_amb=amb)
    S = np.zeros(L.N_STATS)
    temp, booked, b, g, _ = cf.start.py_func(S, params(P))
    assert temp == amb and S[L.S_CLUTCH_TEMP_MAX] == amb
    for k in range(1, 200001):  # 2000 s, almost three time constants
        S[L.S_E_CLUTCH_LOSS] += p * DT
        temp, booked = cf.heat.py_func(temp, booked, b, g, S, params(P))
        if k % 10000 == 0:
            ref = amb + p * r * (1.0 - math.exp(-k * DT / (r * c)))
            assert temp == pytest.approx(ref, rel=1e-10), k
    assert S[L.S_CLUTCH_TEMP_MAX] == temp == S[L.S_CLUTCH_TEMP_FINAL]
    # and it cools back along exp(-t / (R C)) with no power
    t_hot = temp
    for k in range(1, 72001):
        temp, booked = cf.heat.py_func(temp, booked, b, g, S, params(P))
    assert temp - amb == pytest.approx((t_hot - amb) * math.exp(-720.0 / (r * c)), rel=1e-10)
    assert S[L.S_CLUTCH_TEMP_MAX] == t_hot


def _factor_ref(slip, temp, k_s, s_sat, k_f, onset):
    mu_slip = 1.0 + k_s * np.minimum(np.abs(slip), s_sat) / s_sat
    fade = np.maximum(1.0 - k_f * np.maximum(temp - onset, 0.0), 0.1)
    return mu_slip * fade


@pytest.mark.parametrize("k_s, sat_rpm, k_f, onset", [(0.1, 100.0, 0.0015, 200.0), (-0.05, 300.0, 0.004, 150.0),
                                                      (0.0, 100.0, 0.002, 20.0), (0.3, 50.0, 0.0, 200.0),
                                                      (1.0, 100.0, 0.005, 200.0), (-0.5, 100.0, 0.0, 200.0)])
def test_the_factor_is_the_formula_in_slip_and_temperature(k_s, sat_rpm, k_f, onset):
    P = _P(cl_slip_gain=k_s, cl_slip_sat=sat_rpm * RPM, cl_fade=k_f, cl_fade_onset=onset)
    rng = np.random.default_rng(7)
    slip = rng.uniform(-80.0, 80.0, 300)  # [rad/s], both directions, inside and beyond saturation
    temp = rng.uniform(-20.0, 600.0, 300)  # [degC], below and above the onset, down to the floor
    got = np.array([cf.factor(s, t, params(P)) for s, t in zip(slip, temp)])
    assert np.allclose(got, _factor_ref(slip, temp, k_s, sat_rpm * RPM, k_f, onset), rtol=1e-14, atol=0)
    # the directions: mu grows (k_s > 0) with slip up to saturation, then stays; it fades when hot
    cold = onset - 1.0
    if k_s > 0:
        assert cf.factor(0.0, cold, params(P)) == 1.0 < cf.factor(0.5 * sat_rpm * RPM, cold, params(P)) < cf.factor(sat_rpm * RPM, cold, params(P))
        assert cf.factor(sat_rpm * RPM, cold, params(P)) == cf.factor(3 * sat_rpm * RPM, cold, params(P)) == pytest.approx(1 + k_s)
    if k_f > 0:
        assert cf.factor(0.0, onset + 50.0, params(P)) == pytest.approx(1.0 - 50.0 * k_f)
        assert cf.factor(0.0, onset + 50.0, params(P)) < cf.factor(0.0, onset + 10.0, params(P)) < cf.factor(0.0, onset, params(P)) == 1.0


def test_the_reference_bus_factor_is_exactly_one():
    for s, t in [(0.0, 40.0), (30.0, 400.0), (-200.0, 1000.0)]:
        assert cf.factor(s, t, params(ST.P)) == 1.0
    # and the loop skips it: the nominal capacity does not wait for the slip
    assert not cf.start.py_func(np.zeros(L.N_STATS), params(ST.P))[4]
    assert cf.start.py_func(np.zeros(L.N_STATS), params(_P(cl_fade=1e-3)))[4]
    assert cf.start.py_func(np.zeros(L.N_STATS), params(_P(cl_slip_gain=-0.01)))[4]


def _slipping(run):
    """Samples k >= 1 slipping all step: (|t_c|, nominal capacity at the position, slip at the
    step's start [rad/s])."""
    st = run["clutch.state"]
    k = np.nonzero((st[1:] == SLIP) & (st[:-1] == SLIP) & (np.abs(run["clutch.torque"][1:]) > 1.0))[0] + 1
    cap = np.array([clutch_capacity(x, C_X, C_T) for x in run["clutch.position"][k]])
    slip0 = run["engine.speed"][k - 1] - run["clutch.speed"][k - 1]
    return np.abs(run["clutch.torque"][k]), cap, slip0


def test_a_hot_clutch_transmits_less_at_the_same_position():
    """Facings held at 300 degC (ambient there, a huge heat capacity) with a 0.15 %/K fade above
    200 degC: every slipping step transmits 0.85 of the nominal capacity at its position, the
    cold clutch all of it."""
    hot = dict(cl_fade=0.0015, cl_fade_onset=200.0, cl_t_amb=300.0, cl_th_cap=1e12)
    tc_h, cap_h, _ = _slipping(simulate("ece15", ST.with_params(**hot)).run)
    tc_c, cap_c, _ = _slipping(simulate("ece15", ST.with_params(**dict(hot, cl_t_amb=40.0))).run)
    assert len(tc_h) > 50 and len(tc_c) > 50
    assert np.allclose(tc_h / cap_h, 0.85, rtol=1e-9)
    assert np.allclose(tc_c / cap_c, 1.0, rtol=1e-12)


@pytest.fixture(scope="module")
def runs():
    real = ST.with_params(cl_slip_gain=0.10, cl_slip_sat=100.0 * RPM, cl_fade=0.0015, cl_fade_onset=200.0)
    return simulate("ctcbc", ST), simulate("ctcbc", real)


def test_the_hcu_engages_a_real_friction_clutch_with_its_nominal_inverse(runs):
    """+10 % mu at 100 rpm slip (the HCU's position-for-torque inverse still the nominal curve):
    the cycle completes, the engagements are within a few of the nominal ones, the energy
    balance closes, and the slipping torque is the real-friction one."""
    nominal, real = runs
    sn, sr = nominal.summary, real.summary
    assert abs(sr.n_engagements - sn.n_engagements) <= 3 and sr.n_launches == sn.n_launches
    assert abs(sr.balance_relative) < 1e-8
    assert sr.rms_error_kmh < 1.0
    assert sr.fuel_l_per_100km == pytest.approx(sn.fuel_l_per_100km, rel=0.03)
    tc, cap, slip0 = _slipping(real.run)
    f = 1.0 + 0.10 * np.minimum(np.abs(slip0), 100.0 * RPM) / (100.0 * RPM)
    assert np.allclose(tc / cap, f, rtol=1e-9)
    assert np.max(tc / cap) > 1.09  # the HCU did slip the clutch hard enough to see the gain


def test_the_slip_loss_is_booked_from_the_real_clutch_torque(runs):
    """The booked clutch loss is the recorded slipping torque times the mid-step slip (the
    locks' snaps add a few joules)."""
    for res in runs:
        run = res.run
        st = run["clutch.state"]
        k = np.nonzero((st[1:] == SLIP) & (st[:-1] == SLIP))[0] + 1
        we, wi = run["engine.speed"], run["clutch.speed"]
        slip_mid = 0.5 * (we[k - 1] + we[k]) - 0.5 * (wi[k - 1] + wi[k])
        e = float(np.sum(run["clutch.torque"][k] * slip_mid) * DT)
        assert res.summary.energy["clutch_slip_loss"] == pytest.approx(e, rel=0.02)


def test_adiabatic_facings_store_exactly_the_booked_clutch_loss():
    """With no cooling (R_th -> infinity) the facings' temperature rise is the booked clutch
    loss over the heat capacity: the thermal model takes its heat from the energy books."""
    res = simulate("ece15", ST.with_params(cl_th_res=1e9, cl_th_cap=5000.0, cl_t_amb=25.0), record=False)
    e = res.summary.energy["clutch_slip_loss"]
    assert e > 1e4
    assert res.stats[L.S_CLUTCH_TEMP_FINAL] - 25.0 == pytest.approx(e / 5000.0, rel=1e-6)
    # never cooled (the mid-step slip power of a step that ends locking may be a few uJ < 0)
    assert res.stats[L.S_CLUTCH_TEMP_MAX] == pytest.approx(res.stats[L.S_CLUTCH_TEMP_FINAL], abs=1e-6)


def test_bad_friction_keys_are_refused(tmp_path):
    import shutil

    from hevval.core.errors import HevvalInputError
    from hevval.models import default_vehicle_dir

    for key, bad in [("friction_slip_gain", "2.0"), ("thermal_capacity_J_per_K", "0.0"),
                     ("friction_fade_per_K", "-0.001"), ("ambient_degC", "true")]:
        d = tmp_path / key
        shutil.copytree(default_vehicle_dir(), d)
        toml = d / "vehicle.toml"
        lines = [(f"{key} = {bad}" if ln.split("=")[0].strip() == key else ln) for ln in toml.read_text().splitlines()]
        toml.write_text("\n".join(lines) + "\n")
        with pytest.raises(HevvalInputError, match=key):
            setup(str(d))


@pytest.mark.parametrize("k_s", [0.10, -0.10])
def test_a_slip_gain_alone_switches_the_real_friction_on(k_s):
    """The factor acts with either key alone: a slip gain with no fade (rising mu, as organic
    facings; or falling, as the pin-on-disc studies found) gives the slipping torque
    f = 1 + k_s min(|s|, s_sat) / s_sat of the nominal capacity at every slipping step."""
    tc, cap, slip0 = _slipping(simulate("ece15", ST.with_params(cl_slip_gain=k_s, cl_slip_sat=100.0 * RPM,
                                                                cl_fade=0.0)).run)
    assert len(tc) > 50
    f = 1.0 + k_s * np.minimum(np.abs(slip0), 100.0 * RPM) / (100.0 * RPM)
    assert np.allclose(tc / cap, f, rtol=1e-9)
    assert np.max(np.abs(tc / cap - 1.0)) > 0.05
