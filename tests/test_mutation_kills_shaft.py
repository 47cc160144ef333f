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
