r"""Road-load identification: A, B, C of eq. (25), F = A + B V + C V^2, by linear
least squares on the longitudinal balance of eq. (26) (level road):

    delta m dV/dt = F_drive - (A + B V + C V^2)

with F_drive from, in order of preference:

* ``traction``: the measured gearbox output torque (and mechanical brake torque)
  through the final drive and wheel radius, eqs. (23), (24); delta from the
  wheels only (the measured torque already carries the upstream inertias);
* ``coastdown``: zero on coast-down segments -- clutch open or neutral, brake
  off, speed falling, at least :data:`MIN_SEGMENT` s above :data:`MIN_SPEED`;
* ``battery``: a BEV without torque channels, from the pack's terminal power
  P = V_b I: F_drive V = eta_d P_out - P_in / eta_r ... written linearly as
  F_drive V = k_d max(-P, 0) + k_r min(-P, 0) - P_aux, with k_d (drive
  efficiency), k_r (1 / regeneration efficiency) and the auxiliary power
  identified with A, B, C (each sample's balance multiplied by V).

dV/dt is the zero-phase-filtered derivative of the measured speed
(:func:`hevval.core.filters.derivative`, 1 Hz).  Units: N, N/(m/s), N/(m/s)^2.

Signs: A, B, C >= 0 (a road load that pushes the car, or falls with speed, is
not eq. (25)'s), and for the battery source 0 < k_d <= 1, k_r >= 1 and
P_aux >= 0, by bounded least squares (``scipy.optimize.lsq_linear``); a bound
that is reached is said in the notes.  Unconstrained, single real cycles gave
A or B < 0, which the vehicle loader then refused after the folder was written.

A battery-electric vehicle without torque channels is scored from battery
power (:func:`battery_power_model`): the battery power the road load, the
inertia and the fitted drive efficiencies need for the measured speed, against
the measured battery power.  Its result is written as ``[electric_drive]``
(mass, A, B, C, efficiencies, auxiliary power), and into ``[body]`` as well
when the base vehicle has one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hevval.core.errors import HevvalInputError
from hevval.identify import lsq
from hevval.identify.params import Estimate, Identified

MIN_SPEED = 1.0  # [m/s] below it, tyre and dyno-roll friction are not eq. (25)'s
MIN_SEGMENT = 3.0  # [s] shortest coast-down segment used
MIN_SPEED_SPAN = 5.0  # [m/s] speed range needed to separate A, B and C
ACCEL_CUTOFF = 1.0  # [Hz]
EDGE = 1.0  # [s] trimmed from each end of a coast-down segment: the filtered dV/dt still
# carries the drive phase's acceleration there


def coastdown_mask(run, rate: float) -> np.ndarray:
    """Samples on coast-down segments (clutch open or neutral, brake off, speed falling)."""
    from hevval.core.filters import derivative

    v = run["vehicle.speed"]
    open_ = np.zeros(v.size, bool)
    if "amt.gear" in run:
        open_ |= run["amt.gear"] == 0
    if "clutch.state" in run:
        open_ |= run["clutch.state"] == 0
    brake_off = run["vehicle.brake_torque"] < 1.0 if "vehicle.brake_torque" in run else np.ones(v.size, bool)
    m = open_ & brake_off & (derivative(v, rate, ACCEL_CUTOFF) < 0) & (v > MIN_SPEED)
    # keep segments of at least MIN_SEGMENT after trimming EDGE from both ends
    out = np.zeros_like(m)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], m.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        e = int(round(EDGE * rate))
        if b - a - 2 * e >= MIN_SEGMENT * rate:
            out[a + e:b - e] = True
    return out


def _rows(name, run, body, mass, source):
    """(X, y, mask) of one run's balance for ``source``; X columns A, B, C (+ battery terms)."""
    from hevval.models.vehicle import rotating_mass_factor, tractive_force
    from hevval.core.filters import derivative

    rate = run.rate
    v = run["vehicle.speed"]
    a = derivative(v, rate, ACCEL_CUTOFF)
    delta = rotating_mass_factor(body) if body is not None else 1.0
    inertial = delta * mass * a
    if source == "traction":
        f = tractive_force(run["amt.output_torque"], body)
        if "vehicle.brake_torque" in run:
            f = f - np.abs(run["vehicle.brake_torque"]) / body.wheel_radius
        mask = v > MIN_SPEED
        return np.column_stack([np.ones_like(v), v, v * v]), f - inertial, mask
    if source == "coastdown":
        mask = coastdown_mask(run, rate)
        return np.column_stack([np.ones_like(v), v, v * v]), -inertial, mask
    p_out = -run["battery.voltage"] * run["battery.current"]  # + when the pack delivers
    mask = v > MIN_SPEED
    x = np.column_stack([v, v * v, v ** 3, -np.maximum(p_out, 0), -np.minimum(p_out, 0), np.ones_like(v)])
    return x, -inertial * v, mask


def source_of(run) -> str | None:
    if "amt.output_torque" in run:
        return "traction"
    if ("amt.gear" in run or "clutch.state" in run):
        return "coastdown"
    if "battery.voltage" in run and "battery.current" in run:
        return "battery"
    return None


def fit_roadload(runs: list[tuple[str, object]], mass: float, body=None) -> Identified:
    """A [N], B [N/(m/s)], C [N/(m/s)^2] from ``runs`` (name, Run); ``mass`` [kg]; ``body``
    (BodyParams) for the final drive, wheel radius and wheel inertia of the traction source."""
    xs, ys, groups, sources = [], [], [], []
    for k, (name, run) in enumerate(runs):
        if "vehicle.speed" not in run:
            raise HevvalInputError(name, "road-load identification needs vehicle.speed")
        src = source_of(run)
        if src == "traction" and body is None:
            raise HevvalInputError(name, "traction force from the output torque needs --base (final drive, wheel radius)")
        if src is None:
            raise HevvalInputError(name, "no coast-down segment (no gear or clutch channel), no measured traction "
                                         "(amt.output_torque) and no battery power: road load not identifiable")
        x, y, m = _rows(name, run, body, mass, src)
        if src == "coastdown" and m.sum() == 0:
            raise HevvalInputError(name, f"no coast-down segment (clutch open or neutral, brake off, speed falling "
                                         f"for {MIN_SEGMENT:g} s above {MIN_SPEED:g} m/s): road load not identifiable")
        v = run["vehicle.speed"][m]
        if v.size == 0 or np.ptp(v) < MIN_SPEED_SPAN:
            raise HevvalInputError(name, f"speed spans {0 if v.size == 0 else np.ptp(v):.1f} m/s on the usable "
                                         f"samples; A, B and C need {MIN_SPEED_SPAN:g} m/s")
        xs.append(x[m]), ys.append(y[m]), groups.append(np.full(int(m.sum()), k)), sources.append(src)
    if len(set(s == "battery" for s in sources)) > 1:
        raise HevvalInputError(runs[0][0], "runs mix battery-power and force sources: identify them apart")
    x, y, g = np.vstack(xs), np.concatenate(ys), np.concatenate(groups)
    names = [("A", "N"), ("B", "N/(m/s)"), ("C", "N/(m/s)^2")]
    lo, hi = [0.0, 0.0, 0.0], [np.inf] * 3
    if sources[0] == "battery":
        names += [("drive_efficiency", "1"), ("regen_inverse_efficiency", "1"), ("aux_power", "W")]
        lo += [1e-3, 1.0, 0.0]
        hi += [1.0, np.inf, np.inf]
    beta, active = _bounded(x, y, np.array(lo), np.array(hi))
    e = y - x @ beta
    cov = lsq.sandwich_covariance(x, e, groups=g)
    sig = cov.sigma
    est = [Estimate(n, float(b), u, float(b - lsq.Z95 * s), float(b + lsq.Z95 * s),
                    note="at its bound" if a else "")
           for (n, u), b, s, a in zip(names, beta, sig, active)]
    notes = [f"force from {', '.join(sorted(set(sources)))}; mass {mass:g} kg; "
             f"intervals from batches of {cov.batch} samples"]
    held = [n for (n, _), a in zip(names, active) if a]
    if held:
        notes.append(f"held at a physical bound (A, B, C >= 0; 0 < drive efficiency <= 1; regeneration "
                     f"inverse efficiency >= 1; auxiliaries >= 0): {', '.join(held)}; the unconstrained "
                     "least-squares value lies beyond it (the runs do not separate the terms)")
    return Identified("roadload", [n for n, _ in runs], est, notes, extra={"source": sources[0]})


def _bounded(x: np.ndarray, y: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """argmin |x b - y| with lo <= b <= hi (``scipy.optimize.lsq_linear`` on unit-norm columns),
    and which bounds are active."""
    from scipy.optimize import lsq_linear

    scale = np.linalg.norm(x, axis=0)
    scale[scale == 0] = 1.0
    sol = lsq_linear(x / scale, y, bounds=(lo * scale, hi * scale), method="bvls", tol=1e-12)
    b = sol.x / scale
    active = np.asarray(sol.active_mask) != 0 if getattr(sol, "active_mask", None) is not None else \
        (np.isclose(b, lo) | np.isclose(b, hi))
    return b, active


def battery_power_model(run, params: dict, mass: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(measured, modelled battery power [W, + delivered], samples scored) of a BEV run.

    The modelled power is what the measured speed needs through the identified road load
    and drive: wheel power P_w = (m dV/dt + A + B V + C V^2) V, battery power
    (P_w + P_aux) / k_d when positive, (P_w + P_aux) / k_r when not -- the inverse of the
    fitted balance F V = k_d P+ + k_r P- - P_aux.  Scored above :data:`MIN_SPEED`, where the
    balance was fitted.  ``params``: A [N], B [N/(m/s)], C [N/(m/s)^2], drive_efficiency,
    regen_inverse_efficiency, aux_power [W]."""
    from hevval.core.filters import derivative

    v = run["vehicle.speed"]
    a = derivative(v, run.rate, ACCEL_CUTOFF)
    need = (mass * a + params["A"] + params["B"] * v + params["C"] * v * v) * v + params["aux_power"]
    model = np.where(need > 0, need / params["drive_efficiency"], need / params["regen_inverse_efficiency"])
    measured = -run["battery.voltage"] * run["battery.current"]
    return measured, model, v > MIN_SPEED


#: the [electric_drive] keys of a BEV road-load result, from the Estimate names
ELECTRIC_DRIVE_KEYS = {"A": "road_load_A_N", "B": "road_load_B_N_per_mps", "C": "road_load_C_N_per_mps2",
                       "drive_efficiency": "drive_efficiency", "regen_inverse_efficiency": None,
                       "aux_power": "aux_power_W"}


def identify_roadload(runs, base=None, mass_kg: float | None = None):
    """(sections, files, Identified) for the writer: the base's [body] with A, B, C replaced;
    for a battery-electric run without torque channels (battery source) an
    ``[electric_drive]`` section too, and then a base without [body] will do given the mass."""
    from hevval.core.errors import read_toml
    from hevval.models.params import load_vehicle

    if base is None:
        raise HevvalInputError(runs[0][0], "roadload needs --base: the [body] section it writes also holds the "
                                           "wheel radius and final drive the vehicle_speed check uses")
    veh = load_vehicle(base)
    battery_only = bool(runs) and all(source_of(r) == "battery" for _, r in runs)
    if veh.body is None and not battery_only:
        raise HevvalInputError(base, "--base has no [body] section (a battery-electric run scored from battery "
                                     "power needs none, only --mass-kg)")
    mass = mass_kg if mass_kg is not None else (veh.body.mass if veh.body is not None else None)
    if mass is None:
        raise HevvalInputError(base, "--base has no [body] section: give the vehicle mass with --mass-kg")
    ident = fit_roadload(runs, mass, veh.body)
    sections = {}
    if veh.body is not None:
        raw = dict(read_toml(Path(base) / "vehicle.toml", "vehicle file")["body"])
        raw.update({"mass_kg": mass, "road_load_A_N": ident.get("A").value,
                    "road_load_B_N_per_mps": ident.get("B").value, "road_load_C_N_per_mps2": ident.get("C").value})
        sections["body"] = raw
    if ident.extra.get("source") == "battery":
        sections["electric_drive"] = {"mass_kg": mass, **{
            key: ident.get(name).value for name, key in ELECTRIC_DRIVE_KEYS.items() if key},
            "regen_efficiency": 1.0 / ident.get("regen_inverse_efficiency").value}
    return sections, {}, ident


def electric_drive_of(vehicle) -> dict | None:
    """The ``[electric_drive]`` section of a loaded vehicle as :func:`battery_power_model`'s
    parameters (and ``mass``), or None; a value of the wrong type or sign is bad input."""
    from hevval.core.schema import number

    sec = (vehicle.raw or {}).get("electric_drive")
    if not isinstance(sec, dict):
        return None
    where = vehicle.path

    def val(key, lo=0.0, hi=None, lo_open=False):
        if key not in sec:
            raise HevvalInputError(where, f"[electric_drive] missing '{key}'")
        return number(where, f"[electric_drive] {key}", sec[key], lo, hi, lo_open)

    out = {name: val(key) for name, key in ELECTRIC_DRIVE_KEYS.items() if key and key != "drive_efficiency"}
    out["drive_efficiency"] = val("drive_efficiency", 0.0, 1.0, lo_open=True)
    out["regen_inverse_efficiency"] = 1.0 / val("regen_efficiency", 0.0, 1.0, lo_open=True)
    out["mass"] = val("mass_kg", 0.0, None, lo_open=True)
    return out
