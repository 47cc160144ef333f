"""The compliant driveline with backlash (hevval/sim/shaft.py) against closed forms and the rigid model.

The step function is driven directly (compiled, as the loop calls it) for the mode, the static
twist, the gap crossing and the ringing; the whole loop for the energy balance and the cycles.
"""

import math
import shutil

import numpy as np
import pytest

from hevval.core.errors import HevvalInputError
from hevval.models import default_vehicle_dir
from hevval.sim import layout as L
from hevval.sim import shaft
from hevval.sim.simulate import setup, simulate
from hevval.sim._records import params as record_of

ST = setup()
P0 = ST.P
RATIOS, EFFS = ST.table("ratios"), ST.table("effs")
R, I0, M = P0[L.P_WHEEL_RADIUS], P0[L.P_I0], P0[L.P_MASS] + P0[L.P_WHEEL_INERTIA] / P0[L.P_WHEEL_RADIUS] ** 2
J_LOCKED = P0[L.P_J_E] + P0[L.P_J_IN] + P0[L.P_J_M]
J_OPEN = P0[L.P_J_IN] + P0[L.P_J_M]
# the recommended true-plant values (the reference file's, with the model switched off there)
K, C, BETA = P0[L.P_SHAFT_K], P0[L.P_SHAFT_C], P0[L.P_SHAFT_BETA]


def params(k=K, c=C, beta=BETA, dt=0.01, eta0=None):
    P = P0.copy()
    P[L.P_DRV_COMPLIANT] = 1.0
    P[L.P_SHAFT_K], P[L.P_SHAFT_C], P[L.P_SHAFT_BETA], P[L.P_DT] = k, c, beta, dt
    if eta0 is not None:
        P[L.P_ETA0] = eta0
    return P


def j_eq(gear, locked, eta_g, eta0):
    """Wheel-side J_1 J_2 / (J_1 + J_2): upstream J_up G^2 E (driving), vehicle M r^2."""
    g = RATIOS[gear - 1] * I0
    j1 = (J_LOCKED if locked else J_OPEN) * g * g * eta_g * eta0
    j2 = M * R * R
    return j1 * j2 / (j1 + j2)


def run(P, n, gear=1, locked=True, t_e=0.0, t_m=0.0, t_c=0.0, v=1.0, rel=0.0, th=0.0, f_b=0.0, eta_g=None,
        t_e_at=None):
    """n steps of shaft.step; ``rel`` the initial relative speed at the wheel [rad/s]; ``t_e_at(i)``
    an engine torque per step.  Returns arrays (shaft torque at the wheel, t_go, twist, V, w_in) and S."""
    S = np.zeros(L.N_STATS)
    i_g = RATIOS[gear - 1]
    eta_g = EFFS[gear - 1] if eta_g is None else eta_g
    g = i_g * I0
    kk = g / R
    w_in = g * (v / R + rel)
    w_e = w_in
    out = np.empty((n, 5))
    for i in range(n):
        te = t_e if t_e_at is None else t_e_at(i)
        v, w_in, w_e, a_v, tc, t_gi, t_go, t_w, f_b_app, th, rl = shaft.step(
            True, locked, te, t_m, t_c, v, w_in, w_e, th, kk, i_g, eta_g, f_b, 0.0, M, S, P)
        out[i] = (t_w, t_go, th, v, w_in)
    return out, S


def energy(P, out, gear, locked):
    """Kinetic + spring energy [J] after each step (upstream, vehicle, spring)."""
    th, v, w_in = out[:, 2], out[:, 3], out[:, 4]
    dz = np.sign(th) * np.maximum(np.abs(th) - P[L.P_SHAFT_BETA], 0.0)
    j_up = J_LOCKED if locked else J_OPEN
    return 0.5 * j_up * w_in ** 2 + 0.5 * M * v ** 2 + 0.5 * P[L.P_SHAFT_K] * dz ** 2


def test_reference_bus_is_rigid_and_the_recommended_values_are_set():
    assert P0[L.P_DRV_COMPLIANT] == 0.0
    assert K > 0 and C > 0 and 0 < BETA < 0.1


def test_free_oscillation_frequency_and_amplitude_match_the_closed_form():
    """No damping, no gap, lossless gears: sqrt(k / J_eq), and the trapezoidal (discrete-gradient)
    step keeps the amplitude: the discrete energy is conserved to rounding."""
    P = params(c=0.0, beta=0.0, eta0=1.0)
    n = 400
    out, _ = run(P, n, gear=1, locked=True, rel=0.05, eta_g=1.0)
    ts = out[:, 0]
    crossings = np.flatnonzero(np.sign(ts[1:]) != np.sign(ts[:-1]))
    # linear interpolation of the zero crossings, then the mean period over the whole record
    tz = (crossings + ts[crossings] / (ts[crossings] - ts[crossings + 1])) * 0.01
    period = 2 * np.mean(np.diff(tz))
    w_closed = math.sqrt(K / j_eq(1, True, 1.0, 1.0))
    assert 2 * math.pi / period == pytest.approx(w_closed, rel=0.005)  # Tustin's warping: (w dt)^2 / 12 = 0.2 %
    e = energy(P, out, 1, True)
    assert np.ptp(e) < 1e-10 * e[0]
    amp = np.abs(ts)
    assert amp[-100:].max() == pytest.approx(amp[:100].max(), rel=2e-3)


def test_damped_oscillation_decays_with_the_closed_form_damping():
    P = params(beta=0.0, eta0=1.0)
    out, S = run(P, 300, gear=1, locked=True, rel=0.05, eta_g=1.0)
    ts = out[:, 0]
    peaks = [i for i in range(1, len(ts) - 1) if ts[i] > ts[i - 1] and ts[i] >= ts[i + 1] and ts[i] > 0]
    jq = j_eq(1, True, 1.0, 1.0)
    zeta = C / (2 * math.sqrt(K * jq))
    decrement = math.log(ts[peaks[0]] / ts[peaks[1]])
    assert decrement == pytest.approx(2 * math.pi * zeta / math.sqrt(1 - zeta ** 2), rel=0.05)
    # the energy the oscillation lost is the damper's booked loss
    e = energy(P, out, 1, True)
    e0 = 0.5 * J_LOCKED * (RATIOS[0] * I0 * (1.0 / R + 0.05)) ** 2 + 0.5 * M * 1.0 ** 2
    assert e0 - e[-1] == pytest.approx(S[L.S_E_SHAFT_DAMP], rel=1e-9)
    assert S[L.S_E_SHAFT_PE] == pytest.approx(e[-1] - 0.5 * J_LOCKED * out[-1, 4] ** 2 - 0.5 * M * out[-1, 3] ** 2,
                                              rel=1e-9, abs=1e-9)


def test_static_twist_under_a_constant_torque_is_t_over_k_plus_beta():
    """Vehicle held by the brake, engine torque T through first gear: theta -> G eta T / k + beta,
    and the flange at the gearbox output reads i_g eta_g T."""
    P = params()
    t_e = 400.0
    out, _ = run(P, 2000, gear=1, locked=True, t_e=t_e, v=0.0, f_b=1e6)
    g, eta = RATIOS[0] * I0, EFFS[0] * P[L.P_ETA0]
    assert out[-1, 2] == pytest.approx(g * eta * t_e / K + BETA, rel=1e-6)
    assert out[-1, 1] == pytest.approx(RATIOS[0] * EFFS[0] * t_e, rel=1e-6)
    assert np.all(out[:, 3] == 0.0)  # held, never pushed backwards


def test_gap_is_crossed_with_zero_torque_for_the_closed_form_time():
    """From the driving edge of the gap at a relative speed -w_r, no torques: zero shaft torque
    for 2 beta / w_r; then a torque reversal from the edge at rest under a constant motor torque
    (clutch open): sqrt(2 * 2 beta / alpha_rel)."""
    dt = 0.001
    P = params(dt=dt)
    w_r = 0.2
    out, _ = run(P, 400, gear=1, locked=True, v=5.0, rel=-w_r, th=BETA)
    zero = np.flatnonzero(out[:, 0] != 0.0)
    t_free = zero[0] * dt  # the step that reaches the far edge carries the torque of its part in contact
    assert t_free == pytest.approx(2 * BETA / w_r, abs=1.5 * dt)
    assert np.all(out[: zero[0], 0] == 0.0) and out[zero[0], 0] < 0.0
    t_m = -150.0
    out, _ = run(P, 400, gear=1, locked=False, t_m=t_m, v=5.0, rel=0.0, th=BETA)
    g = RATIOS[0] * I0
    alpha = abs(t_m) / (J_OPEN * g)  # relative acceleration at the wheel side (vehicle unloaded)
    first = np.flatnonzero(out[:, 0] != 0.0)[0]
    assert first * dt == pytest.approx(math.sqrt(4 * BETA / alpha), abs=1.5 * dt)


def test_an_unresolved_clunk_does_not_bounce_and_its_energy_is_booked():
    """Clutch open in 3rd gear (c dt / J_eq = 3: the contact's damping time is not resolved), regen
    motor torque from the driving edge: the input shaft crosses the gap and lands in contact
    rebounding no more than it physically does (the step is L-stable there), and the energy of the bodies and the spring
    changes by the motor's work less the damper's and the numerical loss, to rounding."""
    P = params()
    gear, t_m, n = 3, -40.0, 200
    out, S = run(P, n, gear=gear, locked=False, t_m=t_m, v=8.0, rel=0.0, th=BETA)
    g = RATIOS[gear - 1] * I0
    rel = out[:, 4] / g - out[:, 3] / R
    hit = np.flatnonzero(out[:, 0] != 0.0)[0]
    assert rel[hit - 1] < -0.1  # it arrives fast
    # and rebounds no more than the resolved solution (dt = 0.1 ms: 0.10 of the arrival speed)
    assert rel[hit:].max() < 0.12 * abs(rel[hit - 1])
    e = energy(P, out, gear, False)
    w_in = np.concatenate([[g * 8.0 / R], out[:, 4]])
    work = np.sum(t_m * 0.5 * (w_in[1:] + w_in[:-1])) * P[L.P_DT]
    e0 = 0.5 * J_OPEN * w_in[0] ** 2 + 0.5 * M * 8.0 ** 2
    # the gear and final-drive losses of the shaft torque: (1 - E) of the upstream's share
    eta = EFFS[gear - 1] * P[L.P_ETA0]
    ts = out[:, 0]
    t_gi = np.where(ts >= 0, ts / (g * eta), ts * eta / g)
    u_mid = 0.5 * (w_in[1:] + w_in[:-1]) / g
    gear_losses = np.sum(t_gi * g * u_mid - ts * u_mid) * P[L.P_DT]
    assert S[L.S_E_SHAFT_NUM] > 0.0
    assert e[-1] - e0 == pytest.approx(work - gear_losses - S[L.S_E_SHAFT_DAMP] - S[L.S_E_SHAFT_NUM], abs=1e-9 * e0)


def test_output_torque_rings_at_the_first_mode_after_a_step():
    """A torque step in first gear (clutch locked, preloaded past the gap): the spectrum of the
    gearbox-output torque peaks at the closed-form first mode (within 10 %)."""
    P = params()
    g, eta = RATIOS[0] * I0, EFFS[0] * P[L.P_ETA0]
    t0 = 300.0
    th0 = BETA + g * eta * t0 * (M * R * R) / (M * R * R + J_LOCKED * g * g * eta) / K  # quasi-static preload
    n = 800
    out, _ = run(P, n, gear=1, locked=True, v=3.0, th=th0, t_e_at=lambda i: t0 if i < 50 else 900.0)
    y = out[50:, 1]
    y = y - np.polyval(np.polyfit(np.arange(y.size), y, 1), np.arange(y.size))
    spec = np.abs(np.fft.rfft(y * np.hanning(y.size), 2 ** 16))
    f = np.fft.rfftfreq(2 ** 16, 0.01)
    f_peak = f[np.argmax(spec)]
    f_closed = math.sqrt(K / j_eq(1, True, EFFS[0], P[L.P_ETA0])) / (2 * math.pi)
    assert 2.0 < f_closed < 6.0  # the recommended values: a bus's first mode in low gear
    assert f_peak == pytest.approx(f_closed, rel=0.10)
    assert np.all(out[50:, 0] > 0)  # stays in contact: the ring is the mode, not the gap


@pytest.fixture(scope="module")
def cycles():
    st = ST.with_params(drv_compliant=1.0)
    return {c: (simulate(c, ST, record=False).summary, simulate(c, st, record=False).summary)
            for c in ("ctcbc", "hwfet")}


def test_energy_balance_closes_on_ctcbc_with_the_recommended_values(cycles):
    rigid, comp = cycles["ctcbc"]
    assert abs(comp.balance_relative) <= 1e-9
    e = comp.energy
    assert e["shaft_damper_loss"] > 0.0 and e["shaft_numerical_loss"] >= 0.0
    # what the spring holds at the end is tiny next to what it dissipated (it stores no energy over a cycle)
    assert abs(e["shaft_potential_change"]) < 1e-3 * e["shaft_damper_loss"]
    assert e["synchroniser_loss"] == 0.0  # the gear engages without a snap


def test_cycles_complete_and_fuel_stays_near_the_rigid_model(cycles):
    """The shaft's own loss is ~1e-5 of the fuel energy; the SOC-corrected fuel moves by what the
    HCU does differently (at mu0: HWFET 0.00 %, CTCBC +0.05 %; +0.04 % without the backlash)."""
    for name, (rigid, comp) in cycles.items():
        assert comp.energy["shaft_damper_loss"] < 1e-4 * comp.energy["fuel_chemical"]
        assert comp.fuel_l_per_100km_soc_corrected == pytest.approx(rigid.fuel_l_per_100km_soc_corrected, rel=0.01)
    st = ST.with_params(drv_compliant=1.0, shaft_beta=0.0)
    no_gap = simulate("ctcbc", st, record=False).summary
    assert no_gap.fuel_l_per_100km_soc_corrected == pytest.approx(cycles["ctcbc"][0].fuel_l_per_100km_soc_corrected,
                                                                  rel=0.003)


def test_recorded_channels_use_the_shaft():
    run_ = simulate("ece15", ST.with_params(drv_compliant=1.0)).run
    ratio = run_["amt.input_speed"] / np.maximum(run_["amt.output_speed"], 1e-9)
    eng = (run_["amt.state"] == 0) & (run_["amt.output_speed"] > 5)
    gear = run_["amt.gear"][eng].astype(int)
    assert np.allclose(ratio[eng], RATIOS[gear - 1])  # the flange's shaft speed, not the vehicle's
    a = np.diff(run_["vehicle.speed"]) / 0.01
    assert np.allclose(run_["vehicle.acceleration"][1:], a, atol=1e-9)


@pytest.mark.parametrize("key,value", [("model", "elastic"), ("shaft_stiffness_Nm_per_rad", 0.0),
                                       ("backlash_rad", -0.01), ("shaft_damping_Nms_per_rad", "stiff")])
def test_bad_driveline_values_are_refused_naming_the_key(tmp_path, key, value):
    d = tmp_path / "bus"
    shutil.copytree(default_vehicle_dir(), d)
    toml = d / "vehicle.toml"
    text = toml.read_text()
    lines = [(f"{key} = {value!r}".replace("'", '"') if ln.startswith(key + " ") else ln) for ln in text.splitlines()]
    toml.write_text("\n".join(lines) + "\n")
    with pytest.raises(HevvalInputError, match=key):
        setup(str(d))


def test_clutch_decides_on_the_upstream_body_loaded_by_the_shaft():
    """Locked, gear engaged: the clutch carries T_e - J_e (T_e + T_m - T_load) / J_up and slips once
    that exceeds gamma T_c,max; a slipping clutch locks by an impact with input shaft + motor only."""
    from hevval.sim import clutch
    from hevval.sim.states import LOCK, SLIP

    P = params()
    kk = RATIOS[0] * I0 / R
    t_e, t_m, t_load = 600.0, 50.0, 200.0
    need = t_e - P[L.P_J_E] * (t_e + t_m - t_load) / J_LOCKED
    gamma = P[L.P_GAMMA]
    args = (True, t_e, t_m)
    w = 100.0
    st_hold = clutch.state_step(LOCK, *args, 1.001 * need / gamma, w, w, w / kk, kk, EFFS[0], 0.0, 0.0, M, t_load, record_of(P))
    st_slip = clutch.state_step(LOCK, *args, 0.999 * need / gamma, w, w, w / kk, kk, EFFS[0], 0.0, 0.0, M, t_load, record_of(P))
    assert st_hold[0] == LOCK and st_slip[0] == SLIP
    slip = 0.5  # below the lock threshold
    v = w / kk
    state, t_c, w_e, w_in, v_new, e_lock = clutch.state_step(SLIP, *args, 2000.0, w + slip, w, v, kk, EFFS[0], 0.0,
                                                             0.0, M, t_load, record_of(P))
    assert state == LOCK and v_new == v
    j_e = P[L.P_J_E]
    assert w_in == pytest.approx((j_e * (w + slip) + J_OPEN * w) / (j_e + J_OPEN), rel=1e-12)
    assert e_lock == pytest.approx(0.5 * j_e * J_OPEN / (j_e + J_OPEN) * slip ** 2, rel=1e-12)
