"""Tests that kill the mutants cosmic-ray left alive in hevval/sim/shaft.py (issue 12 item 6;
docs/testing.md, "Numba components").

The pure helpers (no parameter vector: ``dead_zone``, ``spring_torque``, ``shaft_torque``,
``twist_increment``, ``solve_twist``) are held to an independent reference written here: the
dead zone and the potential V = k dz^2 / 2 in numpy, the discrete gradient (V_1 - V_0) / (th_1 - th_0)
from them, and the step's scalar equation d + a T_s(th_0, th_0 + d) = b solved by scipy's brentq
(the residual is strictly increasing: one root).  The step itself is driven through ONE adapter,
:func:`shaft_steps`, the only place that knows its call signature.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from hevval.sim import layout as L
from hevval.sim import shaft
from hevval.sim.simulate import setup
from hevval.sim._records import VehicleState


def dz_ref(th, beta):
    return math.copysign(max(abs(th) - beta, 0.0), th)


def ts_ref(th0, th1, k, c, beta, dt):
    """The shaft torque held over the step: discrete gradient of V = k dz^2 / 2, plus the damper on
    the dead zone's increment."""
    z0, z1 = dz_ref(th0, beta), dz_ref(th1, beta)
    spring = k * z0 if th1 == th0 else 0.5 * k * (z1 * z1 - z0 * z0) / (th1 - th0)
    return spring + c * (z1 - z0) / dt


def root_ref(th0, b, a, k, c, beta, dt):
    def f(d):
        return d + a * ts_ref(th0, th0 + d, k, c, beta, dt) - b
    w = abs(b) + abs(th0) + beta + 1e-6
    while f(-w) > 0 or f(w) < 0:
        w *= 4
    return brentq(f, -w, w, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=500)


def cases(n, seed=12):
    """Twist, b, a, k, c, beta, dt spread over every piece: inside the gap, at its edges, in
    contact either way, stiff (a k >> 1) and soft, with and without damping and gap."""
    rng = np.random.default_rng(seed)
    out = []
    for j in range(n):
        beta = [0.0, 0.02, 0.05][j % 3]
        k = 10 ** rng.uniform(3, 6)
        c = [0.0, 10 ** rng.uniform(1, 4)][j % 2]
        dt = [0.01, 0.001][(j // 2) % 2]
        a = 10 ** rng.uniform(-8, -2)
        th0 = [rng.uniform(-beta, beta), beta, -beta, beta + rng.uniform(0, 0.05), -beta - rng.uniform(0, 0.05)][j % 5]
        b = rng.choice([-1, 1]) * 10 ** rng.uniform(-5, -0.5)
        out.append((th0, b, a, k, c, beta, dt))
    return out


def test_dead_zone_is_the_twist_beyond_the_gap():
    for beta in (0.0, 0.03):
        for th in (-0.1, -0.03, -0.01, 0.0, 0.01, 0.03, 0.0300001, 0.1, -0.0300001):
            assert shaft.dead_zone(th, beta) == pytest.approx(dz_ref(th, beta), abs=1e-17)


def test_spring_torque_is_the_discrete_gradient_of_the_potential():
    k, beta = 2.0e4, 0.03
    pts = (-0.08, -0.04, -0.03, -0.01, 0.0, 0.02, 0.03, 0.05, 0.09)
    for th0 in pts:
        for th1 in pts:
            z0, z1 = dz_ref(th0, beta), dz_ref(th1, beta)
            want = k * z0 if th0 == th1 else 0.5 * k * (z1 * z1 - z0 * z0) / (th1 - th0)
            got = shaft.spring_torque(th0, th1, shaft.dead_zone(th0, beta), shaft.dead_zone(th1, beta), k)
            assert got == pytest.approx(want, rel=1e-12, abs=1e-9), (th0, th1)
            assert shaft.shaft_torque(th0, th1, k, 300.0, beta, 0.01) == pytest.approx(
                ts_ref(th0, th1, k, 300.0, beta, 0.01), rel=1e-12, abs=1e-9), (th0, th1)


def test_twist_increment_is_the_root_of_the_step_equation():
    worst = 0.0
    for th0, b, a, k, c, beta, dt in cases(600):
        d = shaft.twist_increment(th0, b, a, k, c, beta, dt)
        ref = root_ref(th0, b, a, k, c, beta, dt)
        err = abs(d - ref) / (abs(ref) + 1e-12)
        worst = max(worst, err)
        assert d == pytest.approx(ref, rel=1e-9, abs=1e-13), (th0, b, a, k, c, beta, dt)
    assert worst < 1e-9


def test_solve_twist_picks_the_one_consistent_efficiency():
    """Driving (T_s >= 0): the upstream body is J_1 E with E = eta, so 1/J_1 = inv_j1 / eta; dragged:
    E = 1 / eta.  The returned (d, T_s, E) solves its own equation, and T_s has the sign E was
    picked for."""
    eta, inv_j2 = 0.9, 1.0 / (16000 * 0.5 ** 2)
    for j, (th0, b, a, k, c, beta, dt) in enumerate(cases(200, seed=5)):
        inv_j1 = 10 ** (-3 + 3 * (j % 4) / 3)
        tw = (0.5, 1.0)[j % 2]
        d, ts, e = shaft.solve_twist(th0, b / dt, inv_j1, inv_j2, eta, k, c, beta, dt, tw)
        assert e == (eta if ts >= 0.0 else 1.0 / eta)
        h = tw * dt * dt
        ref = root_ref(th0, b, h * (inv_j1 / e + inv_j2), k, c, beta, dt)
        assert d == pytest.approx(ref, rel=1e-9, abs=1e-13)
        assert ts == pytest.approx(ts_ref(th0, th0 + d, k, c, beta, dt), rel=1e-9, abs=1e-6)


# -- the step (through the one adapter) ------------------------------------------------------

ST = setup()
RATIOS, EFFS = ST.table("ratios"), ST.table("effs")
P0 = ST.P
R, I0, ETA0 = P0[L.P_WHEEL_RADIUS], P0[L.P_I0], P0[L.P_ETA0]
M = P0[L.P_MASS] + P0[L.P_WHEEL_INERTIA] / R ** 2
J_E, J_OPEN = P0[L.P_J_E], P0[L.P_J_IN] + P0[L.P_J_M]
J_LOCKED = J_E + J_OPEN
K, C, BETA = P0[L.P_SHAFT_K], P0[L.P_SHAFT_C], P0[L.P_SHAFT_BETA]
DT = 0.01


def compliant(**kw):
    """The reference bus's setup with the compliant driveline on (and parameters changed)."""
    return ST.with_params(drv_compliant=1.0, **kw)


def shaft_steps(st, n, engaged=True, locked=True, gear=1, t_e=0.0, t_m=0.0, t_c=0.0, v=1.0, rel=0.0, th=0.0,
                w_e=None, f_b=0.0, f_rl=0.0):
    """ADAPTER (the one place that calls shaft's functions taking the parameter vector P): ``n``
    steps of the loop's driveline (shaft.advance with the compliant shaft), the input shaft at
    the vehicle's speed plus ``rel`` [rad/s, wheel side].  Returns the start state (V, w_in, w_e,
    theta) and per step (V, w_in, w_e, a_v, t_c, t_gi, t_go, t_w, f_b applied, theta, rel), and S."""
    P = st.P
    i_g, eta_g = (RATIOS[gear - 1], EFFS[gear - 1]) if engaged else (0.0, 1.0)
    g = RATIOS[gear - 1] * I0
    kk = i_g * I0 / R
    w_in = g * (v / R + rel)
    w_e = w_in if w_e is None else w_e
    S = np.zeros(L.N_STATS)
    start = (v, w_in, w_e, th)
    out = np.empty((n, 11))
    veh = VehicleState(v, 0.0, w_in, w_e, th, 0.0)
    for j in range(n):
        veh, a_v, t_c1, t_gi, t_go, t_w, f_b_app = shaft.advance(veh, P[L.P_DRV_COMPLIANT] != 0.0, engaged, locked, t_e,
                                                                t_m, t_c, kk, i_g, eta_g, f_b, f_rl, M, S, P)
        out[j] = (veh.v, veh.w_in, veh.w_e, a_v, t_c1, t_gi, t_go, t_w, f_b_app, veh.twist, veh.rel)
    return start, out, S


@pytest.mark.parametrize("th0", [BETA + 0.01, -BETA - 0.004])
def test_in_neutral_the_twisted_shaft_relaxes_to_the_gap_edge_into_the_damper(th0):
    """Gear out: the massless output side lets the spring go at once to the gap's edge; its
    energy k dz^2 / 2 is the damper's; the vehicle coasts under the brake and road load alone."""
    st = compliant()
    (v0, w0, _, _), out, S = shaft_steps(st, 1, engaged=False, locked=False, v=8.0, th=th0, f_b=500.0, f_rl=300.0)
    dz = th0 - math.copysign(BETA, th0)
    assert out[0, 9] == pytest.approx(math.copysign(BETA, th0), abs=1e-15)
    assert S[L.S_E_SHAFT_PE] == pytest.approx(-0.5 * K * dz * dz, rel=1e-12)
    assert S[L.S_E_SHAFT_DAMP] == pytest.approx(0.5 * K * dz * dz, rel=1e-12)
    assert out[0, 0] == pytest.approx(v0 - DT * 800.0 / M, rel=1e-12)
    assert out[0, 7] == 0.0 and out[0, 10] == 0.0
    # inside the gap nothing moves and nothing is booked
    _, out, S = shaft_steps(st, 1, engaged=False, locked=False, v=8.0, th=0.5 * BETA)
    assert out[0, 9] == 0.5 * BETA and not S.any()


@pytest.mark.parametrize("gear,locked,t_e,t_m,t_c,rel,th", [
    (1, True, 600.0, 100.0, 0.0, 0.0, BETA + 0.02),    # locked, driving, in contact, resolved
    (2, False, 50.0, -300.0, 400.0, 0.3, 0.0),          # slipping, motor braking, from the gap
    (5, True, -50.0, 0.0, 0.0, -0.1, -BETA - 0.005),    # locked, high gear (unresolved contact), dragged
    (3, False, 100.0, 200.0, 150.0, -0.5, BETA),        # slipping, arriving at the driving edge
])
def test_each_body_obeys_newtons_law_over_each_step(gear, locked, t_e, t_m, t_c, rel, th):
    """Upstream: J_up dw_in = (T_src - T_gi) dt with T_gi = T_s / (G E), E = eta_g eta_0 driving,
    1 / (eta_g eta_0) dragged; vehicle: M dV = (T_s / r - F_b - F_rl) dt; the gearbox output is
    T_s through the final drive (eta_0 the same way); a locked clutch carries T_e - J_e dw / dt,
    a slipping one leaves the engine to T_e - T_c."""
    st = compliant()
    f_b, f_rl = 200.0, 350.0
    (v, w_in, w_e, th0), out, _ = shaft_steps(st, 60, gear=gear, locked=locked, t_e=t_e, t_m=t_m, t_c=t_c, v=6.0,
                                              rel=rel, th=th, w_e=None if locked else 150.0, f_b=f_b, f_rl=f_rl)
    g = RATIOS[gear - 1] * I0
    eta = EFFS[gear - 1] * ETA0
    j_up = J_LOCKED if locked else J_OPEN
    t_src = t_e + t_m if locked else t_c + t_m
    assert np.any(out[:, 7] > 0) or np.any(out[:, 7] < 0)
    for row in out:
        v1, w1, we1, a_v, tc, t_gi, t_go, ts, fb_app, th1, rl = row
        assert v1 > 0.0
        e = eta if ts >= 0 else 1.0 / eta
        assert t_gi == pytest.approx(ts / (g * e), rel=1e-12, abs=1e-9)
        assert t_go == pytest.approx(ts / (I0 * ETA0) if ts >= 0 else ts * ETA0 / I0, rel=1e-12, abs=1e-9)
        assert j_up * (w1 - w_in) / DT == pytest.approx(t_src - t_gi, rel=1e-9, abs=1e-6)
        assert M * (v1 - v) / DT == pytest.approx(ts / R - f_b - f_rl, rel=1e-9, abs=1e-6)
        assert a_v == pytest.approx((v1 - v) / DT, rel=1e-12, abs=1e-12)
        assert fb_app == f_b
        if locked:
            assert we1 == w1 and tc == pytest.approx(t_e - J_E * (w1 - w_in) / DT, rel=1e-9, abs=1e-6)
        else:
            assert we1 == pytest.approx(max(w_e + DT * (t_e - t_c) / J_E, 0.0), rel=1e-12)
        # the relative speed at mid-step, final-drive output minus V / r
        assert rl == pytest.approx(0.5 * (w_in + w1) / g - 0.5 * (v + v1) / R, rel=1e-12, abs=1e-12)
        v, w_in, w_e, th0 = v1, w1, we1, th1


@pytest.mark.parametrize("gear,locked,t_e,t_m,t_c,rel,th,f_b", [
    (1, True, 600.0, 100.0, 0.0, 0.0, BETA + 0.02, 0.0),
    (2, False, 50.0, -300.0, 400.0, 0.3, 0.0, 800.0),
    (5, True, -50.0, 0.0, 0.0, -0.1, -BETA - 0.005, 0.0),
    (3, False, 100.0, -40.0, 0.0, -0.5, BETA, 2000.0),
    (6, False, 0.0, -40.0, 0.0, 0.0, BETA, 0.0),
])
def test_the_bodies_and_the_spring_close_the_energy_balance_to_rounding(gear, locked, t_e, t_m, t_c, rel, th, f_b):
    """Kinetic energy of the upstream body and the vehicle plus the spring's k dz^2 / 2 change by
    the source's work less the brake and road load, the gear and final-drive losses, and the
    shaft's booked damper and numerical losses; the booked potential change is the spring's."""
    st = compliant()
    f_rl = 350.0
    (v, w_in, _, th0), out, S = shaft_steps(st, 150, gear=gear, locked=locked, t_e=t_e, t_m=t_m, t_c=t_c, v=6.0,
                                            rel=rel, th=th, w_e=150.0, f_b=f_b, f_rl=f_rl)
    g = RATIOS[gear - 1] * I0
    j_up = J_LOCKED if locked else J_OPEN
    t_src = t_e + t_m if locked else t_c + t_m
    w = np.r_[w_in, out[:, 1]]
    vv = np.r_[v, out[:, 0]]
    w_mid, v_mid = 0.5 * (w[1:] + w[:-1]), 0.5 * (vv[1:] + vv[:-1])
    ts, t_gi, fb = out[:, 7], out[:, 5], out[:, 8]
    work = DT * np.sum(t_src * w_mid - (fb + f_rl) * v_mid)
    gear_loss = DT * np.sum(t_gi * w_mid - ts * w_mid / g)
    assert np.all(gear_loss >= 0.0)
    pe0, pe1 = 0.5 * K * dz_ref(th0, BETA) ** 2, 0.5 * K * dz_ref(out[-1, 9], BETA) ** 2
    assert S[L.S_E_SHAFT_PE] == pytest.approx(pe1 - pe0, rel=1e-9, abs=1e-9)
    e0 = 0.5 * j_up * w[0] ** 2 + 0.5 * M * vv[0] ** 2 + pe0
    e1 = 0.5 * j_up * w[-1] ** 2 + 0.5 * M * vv[-1] ** 2 + pe1
    assert S[L.S_E_SHAFT_DAMP] >= 0.0 and S[L.S_E_SHAFT_NUM] >= -1e-9 * e0
    assert e1 - e0 == pytest.approx(work - gear_loss - S[L.S_E_SHAFT_DAMP] - S[L.S_E_SHAFT_NUM], abs=1e-10 * e0)


def test_a_resolved_step_advances_the_twist_with_the_mid_step_relative_speed():
    """Where the contact's damping time is resolved (first gear, clutch locked) the step is the
    trapezoidal rule: the twist moves by dt times the mid-step relative speed, no numerical loss;
    where it is not (sixth gear, clutch open) the twist moves with the end-of-step speed."""
    st = compliant()
    (_, _, _, th0), out, S = shaft_steps(st, 100, gear=1, locked=True, t_e=500.0, v=4.0, rel=0.2, th=0.0)
    th = np.r_[th0, out[:, 9]]
    assert np.max(np.abs(np.diff(th) - DT * out[:, 10])) < 1e-15
    assert abs(S[L.S_E_SHAFT_NUM]) < 1e-9
    g = RATIOS[5] * I0
    (v, w_in, _, th0), out, S = shaft_steps(st, 100, gear=6, locked=False, t_m=-40.0, v=15.0, rel=0.0, th=BETA)
    th = np.r_[th0, out[:, 9]]
    rel_end = out[:, 1] / g - out[:, 0] / R
    assert np.max(np.abs(np.diff(th) - DT * rel_end)) < 1e-12
    assert S[L.S_E_SHAFT_NUM] > 0.0


def test_the_vehicle_never_rolls_back_and_the_brake_gives_only_what_holds_it():
    """A hard brake from walking speed: V stops at 0 and stays there; the step that stops it
    applies the force Newton's law asks for (at most the commanded one), and at rest the brake
    does no work (0 applied) even with the engine pulling the vehicle back."""
    st = compliant()
    f_b, f_rl = 3.0e4, 300.0
    (v, _, _, _), out, _ = shaft_steps(st, 50, gear=1, locked=True, t_e=-200.0, v=0.4, th=-BETA, f_b=f_b, f_rl=f_rl)
    vv = np.r_[v, out[:, 0]]
    assert np.all(vv >= 0.0) and vv[-1] == 0.0
    stop = np.flatnonzero(out[:, 0] == 0.0)[0]
    assert vv[stop] > 0.0
    ts, fb = out[stop, 7], out[stop, 8]
    assert M * (0.0 - vv[stop]) / DT == pytest.approx(ts / R - fb - f_rl, rel=1e-9)
    assert 0.0 < fb <= f_b
    assert out[stop, 3] == pytest.approx(-vv[stop] / DT, rel=1e-12)
    assert np.all(out[stop + 1:, 8] == 0.0) and np.all(out[stop + 1:, 3] == 0.0)
    # held or not, the twist moves by dt times the mid-step relative speed (first gear, locked:
    # the trapezoidal steps), the vehicle's side at (V + 0) / 2 on the step that stops it
    th = np.r_[-BETA, out[:, 9]]
    assert np.max(np.abs(np.diff(th) - DT * out[:, 10])) < 1e-15
    assert out[stop, 10] == pytest.approx(0.5 * (out[stop - 1, 1] + out[stop, 1]) / (RATIOS[0] * I0)
                                          - 0.5 * vv[stop] / R, rel=1e-12)


def test_the_twist_scheme_follows_the_resolution_of_the_contact_damping():
    """Trapezoidal (the twist moves with the mid-step relative speed) exactly where the contact's
    damping time is resolved, c dt (1 / J_1 + 1 / J_2) <= 1 with J_1 = J_up G^2 eta (driving) and
    J_2 = M r^2; else with the end-of-step speed.  Every gear, clutch locked and open, at the
    recommended damping and at 2 % either side of each one's critical damping."""
    seen = set()
    for gear, locked, f in [(g, lk, f) for g in range(1, 7) for lk in (True, False) for f in (None, 0.98, 1.02)]:
        g = RATIOS[gear - 1] * I0
        j1 = (J_LOCKED if locked else J_OPEN) * g * g * EFFS[gear - 1] * ETA0
        c = C if f is None else f / (DT * (1 / j1 + 1 / (M * R * R)))
        st = compliant(shaft_c=c)
        resolved = c * DT * (1 / j1 + 1 / (M * R * R)) <= 1.0
        (v, w_in, _, th0), out, _ = shaft_steps(st, 1, gear=gear, locked=locked, t_e=150.0, t_c=150.0,
                                                t_m=50.0, v=5.0, rel=0.0, th=BETA + 0.01)
        d = out[0, 9] - th0
        mid, end = DT * out[0, 10], DT * (out[0, 1] / g - out[0, 0] / R)
        assert abs(d - (mid if resolved else end)) < 1e-15, (gear, locked, f)
        assert abs(d - (end if resolved else mid)) > 1e-9, (gear, locked, f)
        seen.add(resolved)
    assert seen == {True, False}


@pytest.mark.parametrize("t_e, th0", [(400.0, 0.0), (-0.02, -BETA), (0.02, BETA)])
def test_held_vehicle_static_flange_torque_through_the_gearbox(t_e, th0):
    """Vehicle held by the brake, engine torque T through first gear, clutch locked: at rest the
    gearbox output carries i_g eta_g T when the engine drives, i_g T / eta_g when it drags (the
    wheels then drive the gearbox), even for a torque of a few hundredths of a N m."""
    st = compliant()
    _, out, _ = shaft_steps(st, 3000, gear=1, locked=True, t_e=t_e, v=0.0, th=th0, f_b=1e6)
    i_g, eta_g = RATIOS[0], EFFS[0]
    want = i_g * eta_g * t_e if t_e > 0 else i_g * t_e / eta_g
    assert out[-1, 6] == pytest.approx(want, rel=1e-6)
    g = i_g * I0
    assert out[-1, 7] == pytest.approx(g * eta_g * ETA0 * t_e if t_e > 0 else g * t_e / (eta_g * ETA0), rel=1e-6)
    assert np.all(out[:, 0] == 0.0)


def test_the_rigid_driveline_closes_the_energy_balance_with_no_shaft_of_its_own():
    """The reference bus (rigid): the whole loop's energy balance closes to rounding, the final
    drive turns at V / r (no relative speed: its loss is never negative) and the shaft books
    nothing; the compliant variant closes it too."""
    from hevval.sim.simulate import simulate

    rigid = simulate("ece15", ST, record=False).summary
    assert abs(rigid.balance_relative) <= 1e-9
    e = rigid.energy
    assert e["final_drive_loss"] > 0.0
    assert e["shaft_damper_loss"] == 0.0 and e["shaft_potential_change"] == 0.0 and e["shaft_numerical_loss"] == 0.0
    comp = simulate("ece15", compliant(), record=False).summary
    assert abs(comp.balance_relative) <= 1e-9 and comp.energy["shaft_damper_loss"] > 0.0
