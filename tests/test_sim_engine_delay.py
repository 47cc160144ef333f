"""The engine transport delay (issue 12 item 7, hevval/sim/engine_delay.py): a dead time of N
whole steps between the ECU's throttle command and the torque (2).

References: the closed-form answer of a delayed first-order lag to a step, the recorded
channels of a whole cycle (throttle = lag of the command N steps earlier, exactly), and the
eigenvalues of the linearised idle loop (1) with the delay, against the simulated decay.
"""

import math

import numpy as np
import pytest

from hevval.core.errors import HevvalInputError
from hevval.sim import engine, engine_delay
from hevval.sim import layout as L
from hevval.sim.engine import ENG_IDLE
from hevval.sim.plant import engine_torque
from hevval.sim.simulate import _finish, setup, simulate
from hevval.sim._records import params

DT = 0.01
ST = _finish(setup(), 0.6, DT)
TAB = {n: ST.table(n) for n in L.TABLE_NAMES}
RECOMMENDED = 0.04  # [s], the true plant's delay recommended for the emulated bench


def _ring(delay_s, dt=DT):
    buf = np.full(L.ENG_DELAY_MAX_STEPS + 1, np.nan)
    ring, i = engine_delay.start.py_func(buf, delay_s, dt)
    return [buf, ring, i], ring - 1


def _push(state, u):
    y, state[2] = engine_delay.step.py_func(state[0], state[1], state[2], u)
    return y


@pytest.mark.parametrize("delay_s, n", [(0.0, 0), (0.004, 0), (0.006, 1), (0.04, 4), (0.044, 4), (0.046, 5),
                                        (0.1, 10), (1.0, 100)])
def test_delay_rounds_to_the_nearest_step(delay_s, n):
    assert engine_delay.delay_steps(delay_s, DT) == n
    assert _ring(delay_s)[1] == n


def test_a_throttle_step_is_answered_exactly_n_steps_later():
    """Command 0 until k0, then 0.7: the throttle is 0 until k0 + N, then the lag's closed form
    0.7 (1 - a^(k - k0 - N + 1)); the torque is eq. (2) of that throttle."""
    w = 130.0
    a = math.exp(-DT / ST.P[L.P_THR_TAU])
    fl = (TAB["fl_x"], TAB["fl_max"], TAB["fl_mot"])
    fm = (TAB["fm_x"], TAB["fm_y"], TAB["fm_z"])
    for delay_s in (0.0, 0.01, 0.04, 0.12):
        buf, n = _ring(delay_s)
        k0, thr = 7, 0.0
        for k in range(60):
            cmd = 0.7 if k >= k0 else 0.0
            d = _push(buf, cmd)
            thr, t_e, mf = engine.step.py_func(thr, d, a, w, *fl, *fm)
            m = k - k0 - n + 1  # steps since the delayed command arrived, this one included
            expect = 0.7 * (1.0 - a ** m) if m > 0 else 0.0
            assert thr == pytest.approx(expect, rel=1e-12, abs=1e-15), (delay_s, k)
            assert t_e == pytest.approx(float(engine_torque(expect, w, *fl)), rel=1e-12)


def test_a_zero_delay_passes_the_command_through_bit_for_bit():
    buf, n = _ring(0.0)
    assert n == 0
    rng = np.random.default_rng(3)
    for u in rng.random(200):
        assert _push(buf, u) == u  # the same float, not just close


@pytest.fixture(scope="module")
def delayed_ece():
    return simulate("ece15", ST.with_params(eng_delay=RECOMMENDED))


def test_in_the_loop_the_throttle_follows_the_command_of_n_steps_ago(delayed_ece):
    run = delayed_ece.run
    cmd, thr = run["engine.throttle_cmd"], run["engine.throttle"]
    w_e = run["engine.speed"]
    a = math.exp(-DT / ST.P[L.P_THR_TAU])
    n = 4

    def err(m):
        return np.max(np.abs(thr[10:] - (a * thr[9:-1] + (1 - a) * cmd[10 - m:len(cmd) - m])))

    assert err(n) < 1e-12
    assert err(n - 1) > 1e-3 and err(n + 1) > 1e-3  # the test would see an off-by-one
    # the torque is (2) of that throttle at the speed the step started from
    fl = (TAB["fl_x"], TAB["fl_max"], TAB["fl_mot"])
    k = np.arange(1, len(thr), 37)
    t_ref = np.array([engine_torque(thr[i], w_e[i - 1], *fl) for i in k])
    assert np.allclose(run["engine.torque"][k], t_ref, rtol=1e-12, atol=1e-9)


def test_the_delayed_run_completes_and_its_balance_closes(delayed_ece):
    s = delayed_ece.summary
    assert abs(s.balance_relative) < 1e-8
    nominal = simulate("ece15", ST, record=False).summary
    assert abs(s.n_engagements - nominal.n_engagements) <= 3
    assert s.rms_error_kmh < 1.0


def test_a_delay_rounding_to_zero_steps_is_the_nominal_run_byte_for_byte():
    a = simulate("ece15", ST).run
    b = simulate("ece15", ST.with_params(eng_delay=0.0049)).run  # 0.49 steps: N = 0
    for name in L.RECORD:
        assert np.array_equal(a[name], b[name]), name


def test_too_long_a_delay_is_refused(tmp_path):
    with pytest.raises(HevvalInputError, match="engine_transport_delay_s"):
        _finish(setup().with_params(eng_delay=0.5), 0.6, 1e-4)  # 5000 steps > the buffer
    import shutil

    from hevval.models import default_vehicle_dir

    d = tmp_path / "bus"
    shutil.copytree(default_vehicle_dir(), d)
    toml = d / "vehicle.toml"
    toml.write_text(toml.read_text().replace("engine_transport_delay_s = 0.0", "engine_transport_delay_s = 1.5"))
    with pytest.raises(HevvalInputError, match="engine_transport_delay_s"):
        setup(str(d))


# -- the idle PI (1) with the delay ---------------------------------------------------------

def _idle_matrix(n, kp, ki, j_e, a, dt):
    """The linearised idle loop as the code steps it, state (dw_k, I_k, tau_k-1, u_k-1 .. u_k-n):
    u_k = -kp dw_k + I_k;  tau_k = a tau_k-1 + (1 - a) u_k-n;  dw_k+1 = dw_k + dt tau_k / J;
    I_k+1 = I_k - ki dt dw_k (torque map linear: flat full-load and motoring curves)."""
    size = 3 + n

    def f(z):
        dw, i_int, tau = z[0], z[1], z[2]
        ring = z[3:]
        u = -kp * dw + i_int
        u_old = ring[n - 1] if n > 0 else u
        tau = a * tau + (1 - a) * u_old
        out = np.empty(size)
        out[0] = dw + dt * tau / j_e
        out[1] = i_int - ki * dt * dw
        out[2] = tau
        if n > 0:
            out[3] = u
            out[4:] = ring[:-1]
        return out

    return np.column_stack([f(e) for e in np.eye(size)])


def _simulate_idle(delay_s, steps, dw0=1.0):
    """The ECU (1), the delay and the engine (2) stepped as the loop does with the clutch open,
    flat torque curves and a 100 N m accessory load; released ``dw0`` [rad/s] above idle."""
    fl_x = np.array([0.0, 400.0])
    fl_max, fl_mot = np.array([1000.0, 1000.0]), np.array([-50.0, -50.0])
    fm = (TAB["fm_x"], TAB["fm_y"], TAB["fm_z"])
    P = ST.P
    w_idle, j_e, load = P[L.P_W_IDLE], P[L.P_J_E], 100.0
    a = math.exp(-DT / P[L.P_THR_TAU])
    buf, _ = _ring(delay_s)
    thr0 = (load + 50.0) / 1050.0  # the equilibrium: the throttle that carries the load
    buf[0][:] = thr0
    w, i_idle, thr = w_idle + dw0, load, thr0
    err = np.empty(steps)
    for k in range(steps):
        cmd, mode, i_idle, _, _ = engine.ecu.py_func(False, False, w, w_idle, 0.0, 0.0, 1000.0, w_idle, i_idle, 0.0,
                                                     params(P), fl_x, fl_max, fl_mot)
        assert mode == ENG_IDLE and 0.0 < cmd < 1.0  # inside the linear range
        thr, t_e, _ = engine.step.py_func(thr, _push(buf, cmd), a, w, fl_x, fl_max, fl_mot, *fm)
        w = w + DT * (t_e - load) / j_e
        err[k] = w - w_idle
    return err


def _rho(delay_s):
    P = ST.P
    A = _idle_matrix(engine_delay.delay_steps(delay_s, DT), P[L.P_IDLE_KP], P[L.P_IDLE_KI], P[L.P_J_E],
                     math.exp(-DT / P[L.P_THR_TAU]), DT)
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def test_the_idle_pi_is_stable_at_the_recommended_delay_and_decays_as_its_eigenvalues_say():
    rho = _rho(RECOMMENDED)
    assert rho < 1.0
    err = _simulate_idle(RECOMMENDED, 1200)
    k1, k2, width = 400, 900, 150  # windows longer than the oscillation's period (~0.7 s)
    e1, e2 = np.max(np.abs(err[k1:k1 + width])), np.max(np.abs(err[k2:k2 + width]))
    assert math.log(e2 / e1) / (k2 - k1) == pytest.approx(math.log(rho), rel=0.03)
    assert np.max(np.abs(err[-100:])) < 1e-3 * np.max(np.abs(err))


def test_a_long_enough_delay_destabilises_the_idle_loop():
    """The same loop with a delay whose eigenvalues leave the unit circle grows, in the model
    and in the components, at the rate the eigenvalues say: the recommended delay's margin
    is real (the idle loop goes unstable at 60 ms)."""
    delay = next(d for d in np.arange(0.02, 0.5, 0.01) if _rho(d) > 1.0)
    assert delay == pytest.approx(0.06)
    rho = _rho(0.08)
    err = _simulate_idle(0.08, 1000, dw0=1e-6)  # small enough to stay linear while it grows
    k1, k2, width = 300, 800, 150
    e1, e2 = np.max(np.abs(err[k1:k1 + width])), np.max(np.abs(err[k2:k2 + width]))
    assert e2 > 10 * e1
    assert math.log(e2 / e1) / (k2 - k1) == pytest.approx(math.log(rho), rel=0.05)


def _push_through(buf, n_push, delay_s, dt, start, step):
    ring, i = start(buf, delay_s, dt)
    out = np.empty(n_push)
    for k in range(n_push):
        out[k], i = step(buf, ring, i, float(k + 1))
    return ring, out


@pytest.mark.parametrize("compiled", [True, False])
def test_the_longest_delay_fits_the_ring(compiled):
    """At the longest delay the buffer allows (N_MAX steps) the command comes back exactly
    N_MAX steps later, in compiled code (the ring on the loop's stack) and as Python (numpy):
    the buffer is N_MAX + 1 long and nothing is written beyond it."""
    from numba import njit

    n_max, dt = L.ENG_DELAY_MAX_STEPS, 1e-4
    if compiled:
        start, step, stack_buffer = engine_delay.start, engine_delay.step, engine_delay.stack_buffer

        @njit
        def run(n_push, delay_s, dt):
            buf = stack_buffer()
            ring, i = start(buf, delay_s, dt)
            out = np.empty(n_push)
            for k in range(n_push):
                out[k], i = step(buf, ring, i, float(k + 1))
            return ring, out

        ring, out = run(n_max + 7, n_max * dt, dt)
    else:
        ring, out = _push_through(engine_delay.stack_buffer(), n_max + 7, n_max * dt, dt,
                                  engine_delay.start.py_func, engine_delay.step.py_func)
    assert ring == n_max + 1
    np.testing.assert_array_equal(out[:n_max], 0.0)  # the command before the start
    np.testing.assert_array_equal(out[n_max:], np.arange(1, 8, dtype=float))
