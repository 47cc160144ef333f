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
    beta = lsq.solve(x, y)
    e = y - x @ beta
    cov = lsq.sandwich_covariance(x, e, groups=g)
    sig = cov.sigma
    names = [("A", "N"), ("B", "N/(m/s)"), ("C", "N/(m/s)^2")]
    if sources[0] == "battery":
        names += [("drive_efficiency", "1"), ("regen_inverse_efficiency", "1"), ("aux_power", "W")]
    est = [Estimate(n, float(b), u, float(b - lsq.Z95 * s), float(b + lsq.Z95 * s))
           for (n, u), b, s in zip(names, beta, sig)]
    notes = [f"force from {', '.join(sorted(set(sources)))}; mass {mass:g} kg; "
             f"intervals from batches of {cov.batch} samples"]
    return Identified("roadload", [n for n, _ in runs], est, notes)


def identify_roadload(runs, base=None, mass_kg: float | None = None):
    """(sections, files, Identified) for the writer: the base's [body] with A, B, C replaced."""
    from hevval.core.errors import read_toml
    from hevval.models.params import load_vehicle

    if base is None:
        raise HevvalInputError(runs[0][0], "roadload needs --base: the [body] section it writes also holds the "
                                           "wheel radius and final drive the vehicle_speed check uses")
    veh = load_vehicle(base)
    if veh.body is None:
        raise HevvalInputError(base, "--base has no [body] section")
    mass = mass_kg if mass_kg is not None else veh.body.mass
    ident = fit_roadload(runs, mass, veh.body)
    raw = dict(read_toml(Path(base) / "vehicle.toml", "vehicle file")["body"])
    raw.update({"mass_kg": mass, "road_load_A_N": ident.get("A").value,
                "road_load_B_N_per_mps": ident.get("B").value, "road_load_C_N_per_mps2": ident.get("C").value})
    return {"body": raw}, {}, ident



