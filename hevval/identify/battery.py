r"""Battery identification: V_oc(SOC), R_0(SOC, sign I) and the RC branches from
measured pack current and voltage.

Model (current + charging, eqs. (8), (9) for ``rint``; RC branches for ``rc1``/``rc2``)::

    V_b = V_oc(SOC) + R_0(SOC, sign I) I + sum_k v_k,   tau_k dv_k/dt = R_k(SOC, sign I) I - v_k

Every table is piecewise linear in SOC, so for fixed time constants V_b is
*linear* in the knot values: V_oc knots (every :data:`OCV_STEP` of SOC),
R_0 and R_k knots (every :data:`R_STEP`, charge and discharge apart).  The
branch columns are the knot-weighted current filtered by the exact
first-order-hold discretisation (:func:`hevval.models.battery.rc_filter`).
The time constants enter nonlinearly: ``scipy.optimize.least_squares`` varies
log tau_k and every residual evaluation solves the linear sub-problem
(variable projection), started from a small grid of time constants.

Regularisation: knots only over the SOC range the runs cover, plus a Tikhonov
penalty on neighbouring-knot differences (prior spread: 10 % of the mean
voltage per OCV step, the mean resistance per R step) that pins knots the
data barely touch to their neighbours; such knots are reported as not
measured.  Intervals: :func:`hevval.identify.lsq.sandwich_covariance` on the
full Jacobian (knots and log tau).

Physical signs: V_oc and every resistance are >= 0 and every time constant
> 0.  The linear sub-problem is a bounded least-squares problem
(``scipy.optimize.lsq_linear``, BVLS, on the Cholesky factor of its
penalised normal equations), the time constants are bounded in log space.

SOC: from the log's ``battery.soc`` when every run has it (capacity from
SOC against charge throughput, eq. (11)); otherwise charge throughput with a
given capacity.  Then the SOC axis has no absolute anchor: the first run
starts at ``soc_anchor`` and **every other run gets its own free initial SOC**,
fitted with the time constants (outer least squares, the knots inside): one
state per run that no log tells.  Its start is the SOC where a first linear
fit with one OCV offset per run puts the run (offset / local OCV slope).
Tying a run's start to its first "resting" voltage instead (as before) put
a polarised sample on the OCV curve, and the shared knots then bent to fit
both runs: R1 < 0 and tau1 = 6,843 s for HWFET + NYCC.  Only V_oc per
ampere-hour is identified, not V_oc against an absolute SOC.

Per-run fit quality (R^2, RMSE with each run's fitted start) is reported, and a
run that fits far worse than the others is named in a note.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hevval.core.errors import HevvalInputError
from hevval.identify import lsq
from hevval.identify.params import Estimate, Identified
from hevval.models.battery import MODELS, n_branches, rc_filter, uniform_step

OCV_STEP = 0.05  # SOC between V_oc knots
R_STEP = 0.10  # SOC between resistance knots
MIN_DURATION = 60.0  # [s] a run shorter than this cannot separate V_oc from R I
MIN_CURRENT_C = 0.10  # excitation: peak |I| at least 10 % of the 1 C rate
MIN_SOC_SWING = 0.005  # SOC change a run needs for the capacity fit
#: starting time constants [s] of the variable-projection search
TAU_GRID = {1: [(1.0,), (5.0,), (20.0,), (80.0,)],
            2: [(1.0, 30.0), (2.0, 60.0), (5.0, 120.0), (0.5, 15.0)]}


@dataclass
class BatteryRun:
    """One run's battery channels on a uniform grid: t [s], current [A, + charging], voltage [V]."""

    name: str
    t: np.ndarray
    current: np.ndarray
    voltage: np.ndarray
    soc: np.ndarray | None = None  # measured SOC 0..1, if logged

    @classmethod
    def from_run(cls, run, name: str | None = None) -> "BatteryRun":
        name = name or (run.meta.source or "run")
        missing = run.missing(("battery.current", "battery.voltage"))
        if missing:
            raise HevvalInputError(name, "battery identification needs " + " and ".join(missing))
        soc = run["battery.soc"] if "battery.soc" in run else None
        return cls(name, np.asarray(run.t, float), np.asarray(run["battery.current"], float),
                   np.asarray(run["battery.voltage"], float), None if soc is None else np.asarray(soc, float))


@dataclass
class BatteryFit:
    """Identified pack; tables on their knot axes, SI units (capacity [A s])."""

    model: str
    capacity: float
    capacity_identified: bool
    coulombic_efficiency: float
    ocv_soc: np.ndarray
    ocv: np.ndarray
    r_soc: np.ndarray
    r0_charge: np.ndarray
    r0_discharge: np.ndarray
    r_charge: list = field(default_factory=list)  # per branch
    r_discharge: list = field(default_factory=list)
    tau: list = field(default_factory=list)
    soc0: dict = field(default_factory=dict)  # run -> initial SOC used
    soc_from_log: bool = True
    free_starts: bool = False  # True: each run but the first had its own fitted initial SOC
    identified: Identified | None = None
    prediction: dict = field(default_factory=dict)  # run -> fitted voltage [V]


def charge_throughput(t, current, eta: float) -> np.ndarray:
    """Charge [A s] from the start, eq. (11)'s integral by the trapezoidal rule (eta on charging)."""
    i = np.asarray(current, float)
    ie = np.where(i > 0, eta * i, i)
    return np.concatenate([[0.0], np.cumsum(0.5 * (ie[1:] + ie[:-1]) * np.diff(t))])


def _check_runs(runs: list[BatteryRun], c_rate: float | None) -> None:
    for r in runs:
        dur = r.t[-1] - r.t[0] if r.t.size else 0.0
        if dur < MIN_DURATION:
            raise HevvalInputError(r.name, f"too short for battery identification ({dur:.0f} s; needs "
                                           f"at least {MIN_DURATION:.0f} s)")
        if c_rate is not None and np.max(np.abs(r.current)) < MIN_CURRENT_C * c_rate:
            raise HevvalInputError(r.name, f"too flat for battery identification: no current above 10 % of "
                                           f"the 1 C rate ({MIN_CURRENT_C * c_rate:.1f} A); resistances not identifiable")
        if np.ptp(r.voltage) <= 0:
            raise HevvalInputError(r.name, "battery voltage is constant: nothing to identify")


def _capacity_from_soc(runs, q) -> tuple[float, float, list[float]]:
    """Capacity [A s] and its sigma from SOC = s0_r + q/Q (least squares over all runs)."""
    n_runs = len(runs)
    rows = [np.column_stack([np.eye(n_runs)[np.full(qr.size, k)], qr]) for k, qr in enumerate(q)]
    x = np.vstack(rows)
    y = np.concatenate([r.soc for r in runs])
    beta = lsq.solve(x, y)
    e = y - x @ beta
    groups = np.concatenate([np.full(qr.size, k) for k, qr in enumerate(q)])
    cov = lsq.sandwich_covariance(x, e, groups=groups).cov
    inv_q, s_inv = beta[-1], math.sqrt(cov[-1, -1])
    if inv_q <= 0:
        raise HevvalInputError(runs[0].name, "logged SOC does not rise with charge: capacity not identifiable")
    return 1.0 / inv_q, s_inv / inv_q ** 2, list(beta[:-1])


def _static_columns(runs, socs, k_ocv, k_r):
    """Columns that do not depend on the time constants: OCV knots, R0 charge, R0 discharge."""
    out = []
    for r, s in zip(runs, socs):
        i = r.current
        hr = lsq.hat_basis(s, k_r)
        out.append(np.hstack([lsq.hat_basis(s, k_ocv), hr * np.where(i > 0, i, 0.0)[:, None],
                              hr * np.where(i > 0, 0.0, i)[:, None]]))
    return np.vstack(out)


def _branch_inputs(runs, socs, k_r):
    """Per run (u, dt): the knot-weighted charge and discharge current columns that drive each
    branch (the same as the R0 columns) and the run's step [s]."""
    out = []
    for r, s in zip(runs, socs):
        i = r.current
        hr = lsq.hat_basis(s, k_r)
        out.append((np.hstack([hr * np.where(i > 0, i, 0.0)[:, None], hr * np.where(i > 0, 0.0, i)[:, None]]),
                    uniform_step(r.t)))
    return out


def _branch_columns(inputs, taus):
    """Per branch the filtered input columns, runs stacked (each run's branches start at rest)."""
    return np.vstack([np.hstack([rc_filter(u, dt, tau) for tau in taus]) for u, dt in inputs])


def _blocks(n_ocv, n_r, n_branch):
    out = [slice(0, n_ocv)]
    start = n_ocv
    for _ in range(2 + 2 * n_branch):
        out.append(slice(start, start + n_r))
        start += n_r
    return out


class _Problem:
    """The penalised linear sub-problem for given time constants, solved by its normal
    equations on unit-norm columns (the static columns' Gram matrix is formed once)."""

    def __init__(self, runs, socs, k_ocv, k_r, n_branch, y, offsets: bool = False):
        self.runs, self.socs, self.k_ocv, self.k_r, self.n_branch, self.y = runs, socs, k_ocv, k_r, n_branch, y
        self.blocks = _blocks(k_ocv.size, k_r.size, n_branch)
        self.n = self.blocks[-1].stop
        self.penalty = None
        self.xs = _static_columns(runs, socs, k_ocv, k_r)
        if offsets:  # one OCV offset per run after the first (free sign), after the knots of every block
            ind = np.zeros((self.xs.shape[0], len(runs) - 1))
            start = 0
            for k, r in enumerate(runs):
                if k:
                    ind[start:start + r.t.size, k - 1] = 1.0
                start += r.t.size
            self.offsets = ind
        else:
            self.offsets = None
        self.inputs = _branch_inputs(runs, socs, k_r) if n_branch else []
        self.gs, self.ys = self.xs.T @ self.xs, self.xs.T @ y

    def set_penalty(self, sigma_e: float, v_mean: float, r_mean: float) -> None:
        rows = [lsq.difference_rows(self.n, self.blocks[0], sigma_e / (0.1 * v_mean))]
        rows += [lsq.difference_rows(self.n, b, sigma_e / max(r_mean, 1e-6)) for b in self.blocks[1:]]
        self.penalty = np.vstack(rows)

    def fit(self, taus):
        """Knot values (and the full design matrix) for time constants ``taus`` [s]: every
        knot of V_oc and of every resistance >= 0 (:func:`nonneg_solve`)."""
        xb = _branch_columns(self.inputs, list(taus)) if taus else np.zeros((self.xs.shape[0], 0))
        if self.offsets is not None:  # (only without branches: the start's first pass)
            xb = np.hstack([xb, self.offsets])
        g = np.block([[self.gs, self.xs.T @ xb], [xb.T @ self.xs, xb.T @ xb]])
        rhs = np.concatenate([self.ys, xb.T @ self.y])
        if self.penalty is not None:
            g = g + self.penalty.T @ self.penalty
        lower = np.zeros(g.shape[0])
        lower[self.n:] = -np.inf  # columns after the knots (per-run OCV offsets) have no sign
        return nonneg_solve(g, rhs, lower), np.hstack([self.xs, xb])


def nonneg_solve(g: np.ndarray, rhs: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """argmin b'Gb - 2 b'rhs subject to b >= ``lower`` (``-inf``: free), G = X'X + P'P.

    The unconstrained solution when it keeps the signs; otherwise bounded least squares
    (``scipy.optimize.lsq_linear``, BVLS) on ||R b - z|| with R'R = G (Cholesky, on
    unit-diagonal scaling) and R'z = rhs, which has the same minimiser."""
    from scipy.optimize import lsq_linear

    scale = np.sqrt(np.diag(g))
    scale[scale == 0] = 1.0
    gs, rs = g / np.outer(scale, scale), rhs / scale
    b = np.linalg.lstsq(gs, rs, rcond=1e-12)[0]
    lo = np.where(np.isfinite(lower), lower * scale, -np.inf)
    if np.all(b >= lo - 1e-12 * np.abs(b).max(initial=1.0)):
        return b / scale
    n = gs.shape[0]
    ridge = 1e-12 * np.trace(gs) / max(n, 1)
    r = np.linalg.cholesky(gs + ridge * np.eye(n)).T  # upper: r'r = gs
    z = np.linalg.solve(r.T, rs)
    sol = lsq_linear(r, z, bounds=(lo, np.full(n, np.inf)), method="bvls", tol=1e-12)
    return sol.x / scale


def fit_battery(runs: list[BatteryRun], model: str = "rc1", capacity_ah: float | None = None,
                coulombic_efficiency: float = 1.0, soc_anchor: float = 0.5) -> BatteryFit:
    """Identify a battery model from ``runs`` (see the module text); bad input raises
    :class:`~hevval.core.errors.HevvalInputError` naming the run.

    ``capacity_ah`` [Ah] is required when a run has no ``battery.soc``; ``coulombic_efficiency``
    applies to charging current (eq. (11)); ``soc_anchor`` is the SOC given to the first run's
    start when there is no SOC channel.
    """
    from threadpoolctl import threadpool_limits

    # The products here are tall and thin (72 000 x 40 for an hour): one BLAS thread does them
    # as fast, and a threaded BLAS on a loaded machine spins (measured 40 s instead of 3 s).
    with threadpool_limits(limits=1, user_api="blas"):
        return _fit_battery(runs, model, capacity_ah, coulombic_efficiency, soc_anchor)


def _fit_battery(runs, model, capacity_ah, coulombic_efficiency, soc_anchor) -> BatteryFit:
    if model not in MODELS:
        raise HevvalInputError("--model", f"unknown battery model {model!r} (expected {', '.join(MODELS)})")
    if not runs:
        raise HevvalInputError("identify", "no training runs")
    nb = n_branches(model)
    _check_runs(runs, None)  # length and voltage first: they need no capacity
    q = [charge_throughput(r.t, r.current, coulombic_efficiency) for r in runs]
    cap, cap_est, socs, notes = _soc_of_runs(runs, q, capacity_ah, soc_anchor)
    _check_runs(runs, cap / 3600.0)
    _check_excitation(runs, cap / 3600.0)
    y = np.concatenate([r.voltage for r in runs])
    groups = np.concatenate([np.full(r.t.size, k) for k, r in enumerate(runs)])
    free = None
    if socs is None:  # no SOC logged: the first run at the anchor, each other run its own start
        soc0 = _starts_from_offsets(runs, q, cap, soc_anchor, y, groups)
        socs = [s + qr / cap for s, qr in zip(soc0, q)]
        if len(runs) > 1:
            free = [qr / cap for qr in q]
    fit = _fit_on(runs, socs, y, groups, nb, model, free)
    fit.capacity, fit.capacity_identified, fit.coulombic_efficiency = cap, cap_est is not None, coulombic_efficiency
    fit.soc_from_log = all(r.soc is not None for r in runs)
    est = ([cap_est] if cap_est else []) + fit.identified.estimates
    notes = notes + fit.identified.notes + _run_quality(fit, runs)
    fit.identified = Identified("battery", [r.name for r in runs], est, notes,
                                train_metrics=fit.identified.train_metrics, extra=fit.identified.extra)
    return fit


#: a run whose fitted RMSE is this many times the median of the runs' is named as fitting badly
BAD_RUN_FACTOR = 3.0


def _run_quality(fit: "BatteryFit", runs) -> list[str]:
    """One note with every run's fit (R^2, RMSE, its initial SOC), and one naming a run that
    fits far worse than the others: a bad run is visible, not averaged away."""
    m = fit.identified.train_metrics
    parts = [f"{r.name}: R^2 {m[r.name].r2:.4f}, RMSE {m[r.name].rmse:.3g} V, initial SOC {fit.soc0[r.name]:.4f}"
             for r in runs]
    out = ["fit per run (" + ("free initial SOC per run, the first at the anchor" if fit.free_starts else
                              "initial SOC " + ("from the log" if len(runs) == 1 or fit.soc_from_log else "anchored"))
           + "): " + "; ".join(parts)]
    if len(runs) > 1:
        rmse = np.array([m[r.name].rmse for r in runs])
        med = float(np.median(rmse))
        for r, e in zip(runs, rmse):
            if med > 0 and e > BAD_RUN_FACTOR * med:
                out.append(f"run {r.name} fits far worse than the others (RMSE {e:.3g} V against a median of "
                           f"{med:.3g} V): check its channels, or leave it out")
    return out


def _starts_from_offsets(runs, q, cap, anchor, y, groups) -> list[float]:
    """Initial SOC per run for a log without SOC: the first at ``anchor``; each other where a
    linear R-int fit with one OCV offset per run puts it (offset / local OCV slope), all runs
    first laid from the anchor.  The start of the outer fit, not its result."""
    if len(runs) == 1:
        return [anchor]
    socs = [anchor + qr / cap for qr in q]
    s_all = np.concatenate(socs)
    k_ocv = lsq.knot_axis(s_all.min(), s_all.max(), OCV_STEP)
    k_r = lsq.knot_axis(s_all.min(), s_all.max(), R_STEP)
    prob = _Problem(runs, socs, k_ocv, k_r, 0, y, offsets=True)
    beta, _ = prob.fit(())
    ocv = beta[:k_ocv.size]
    out = [anchor]
    for k in range(1, len(runs)):
        c = beta[prob.n + k - 1]
        mid = float(np.mean(socs[k]))
        j = int(np.clip(np.searchsorted(k_ocv, mid) - 1, 0, k_ocv.size - 2))
        slope = (ocv[j + 1] - ocv[j]) / (k_ocv[j + 1] - k_ocv[j])
        out.append(float(np.clip(anchor + c / slope, 0.0, 1.0)) if slope > 0 else anchor)
    return out


def _soc_of_runs(runs, q, capacity_ah, soc_anchor):
    """(capacity [A s], its Estimate or None, SOC per run or None when it must be anchored, notes)."""
    if all(r.soc is not None for r in runs):
        if capacity_ah is not None:
            cap = capacity_ah * 3600
            return cap, None, [r.soc[0] + qr / cap for r, qr in zip(runs, q)], [
                f"capacity {capacity_ah:g} Ah given, not identified"]
        flat = [r.name for r in runs if np.ptp(r.soc) < MIN_SOC_SWING]
        if len(flat) == len(runs):
            raise HevvalInputError(flat[0], f"SOC moves less than {MIN_SOC_SWING:.1%}: capacity not identifiable "
                                            "(give --capacity-ah)")
        cap, s_cap, s0 = _capacity_from_soc(runs, q)
        est = Estimate("capacity", cap / 3600, "Ah", (cap - lsq.Z95 * s_cap) / 3600, (cap + lsq.Z95 * s_cap) / 3600,
                       note="SOC against charge throughput, eq. (11)")
        return cap, est, [s + qr / cap for s, qr in zip(s0, q)], []
    if capacity_ah is None:
        missing = next(r.name for r in runs if r.soc is None)
        raise HevvalInputError(missing, "no battery.soc channel: give the capacity with --capacity-ah")
    note = (f"no SOC channel: SOC from charge throughput with the given {capacity_ah:g} Ah, starting at "
            f"{soc_anchor:g} on {runs[0].name}; only the OCV per ampere-hour is identifiable, not V_oc against "
            "an absolute SOC")
    return capacity_ah * 3600, None, None, [note]


def _check_excitation(runs, c_rate: float) -> None:
    """At least a second of charging and of discharging current above 10 % of the 1 C rate."""
    rate = 1.0 / uniform_step(runs[0].t)
    for what, sign in (("charging", 1.0), ("discharging", -1.0)):
        count = sum(int(np.sum(sign * r.current > MIN_CURRENT_C * c_rate)) for r in runs)
        if count < rate:
            raise HevvalInputError(", ".join(r.name for r in runs),
                                   f"no {what} current above 10 % of the 1 C rate ({MIN_CURRENT_C * c_rate:.1f} A) "
                                   f"for a second: {what} resistance not identifiable")


def _fit_on(runs, socs, y, groups, nb, model, free=None) -> BatteryFit:
    """Fit the knots and time constants on the SOC of each run (``socs``).  ``free``: None,
    or per run its SOC change from its start (q / Q): every run but the first then gets its
    own free initial SOC, fitted with the time constants (``socs`` holds the starting guess)."""
    from scipy.optimize import least_squares

    s_all = np.concatenate(socs)
    pad = 0.2 * OCV_STEP if free else 0.0  # room for the starts to move within the knot axis
    k_ocv = lsq.knot_axis(s_all.min() - pad, s_all.max() + pad, OCV_STEP)
    k_r = lsq.knot_axis(s_all.min() - pad, s_all.max() + pad, R_STEP)
    starts0 = [float(s[0]) for s in socs]
    n_free = len(runs) - 1 if free else 0

    def problem(starts, n_branch):
        ss = socs if not free else [socs[0]] + [st + d for st, d in zip(starts, free[1:])]
        return _Problem(runs, ss, k_ocv, k_r, n_branch, y)

    # a first rint pass for the residual level and the mean resistance of the penalty weights
    first = problem(starts0[1:], 0)
    b0, x0 = first.fit(())
    e0 = y - x0 @ b0
    r_mean = float(np.mean(np.abs(b0[k_ocv.size:]))) or 1e-3
    weights = (float(np.std(e0)), float(np.mean(y)), r_mean)
    cache: dict = {}

    def prob_at(starts):
        key = tuple(np.round(starts, 14))
        if key not in cache:
            cache.clear()
            p = problem(list(starts), nb)
            p.set_penalty(*weights)
            cache[key] = p
        return cache[key]

    def split(theta):
        return _taus_of(theta[:nb]) if nb else (), theta[nb:]

    def resid(theta):
        taus, starts = split(theta)
        prob = prob_at(starts)
        beta, x = prob.fit(taus)
        return x @ beta - y

    theta0_s = np.array(starts0[1:], float) if n_free else np.zeros(0)
    if free:  # a start may move while the run stays on the knot axis
        lo_s = [k_ocv[0] - float(np.min(d)) for d in free[1:]]
        hi_s = [k_ocv[-1] - float(np.max(d)) for d in free[1:]]
        theta0_s = np.clip(theta0_s, lo_s, hi_s)
    else:
        lo_s = hi_s = []
    taus: tuple = ()
    theta = theta0_s
    if nb or n_free:
        grid = TAU_GRID[nb] if nb else [()]
        best = min(grid, key=lambda g: float(np.sum(resid(np.concatenate([_theta_of(g), theta0_s])) ** 2)))
        lo = ([math.log(uniform_step(runs[0].t))] + [math.log(1.2)] * (nb - 1) if nb else []) + list(lo_s)
        hi = [math.log(1e4)] * nb + list(hi_s)
        x0 = np.clip(np.concatenate([_theta_of(best), theta0_s]), np.array(lo) + 1e-12, np.array(hi) - 1e-12)
        sol = least_squares(resid, x0, bounds=(lo, hi), x_scale=1.0, diff_step=1e-3 if not n_free else 1e-4,
                            xtol=1e-8, ftol=1e-10)
        theta = sol.x
        taus, _ = split(theta)
    starts = theta[nb:] if n_free else np.zeros(0)
    prob = prob_at(starts) if (nb or n_free) else problem([], nb)
    if prob.penalty is None:
        prob.set_penalty(*weights)
    beta, x = prob.fit(taus)
    pred = x @ beta
    e = y - pred
    jac = x
    n_outer = nb + n_free
    if n_outer:  # d prediction / d theta at fixed knots, for the intervals of tau and the starts
        cols = []
        for k in range(n_outer):
            th = np.array(theta, float)
            h = 1e-4 if k < nb else 1e-5
            th[k] += h
            t2, s2 = split(th)
            p2 = problem(list(s2), nb) if n_free else prob
            xp = np.hstack([p2.xs, _branch_columns(p2.inputs, list(t2))]) if nb else p2.xs
            cols.append((xp @ beta[:xp.shape[1]] - pred) / h)
        jac = np.hstack([x, np.column_stack(cols)])
    pen = prob.penalty
    if n_outer:
        pen = np.hstack([pen, np.zeros((pen.shape[0], n_outer))])
    cov = lsq.sandwich_covariance(jac, e, pen, groups)
    sig = cov.sigma
    fit = _assemble(model, runs, k_ocv, k_r, nb, beta, sig, taus, pred, cov, x)
    used = [socs[0]] + [st + d for st, d in zip(starts, free[1:])] if free else socs
    fit.soc0 = {r.name: float(s[0]) for r, s in zip(runs, used)}
    fit.free_starts = bool(free)
    if n_free:
        n_lin = x.shape[1]
        for k in range(n_free):
            sd = float(math.sqrt(max(cov.cov[n_lin + nb + k, n_lin + nb + k], 0.0)))
            v = float(starts[k])
            fit.identified.estimates.append(Estimate(f"soc0[{runs[k + 1].name}]", v, "1", v - lsq.Z95 * sd,
                                                     v + lsq.Z95 * sd, note="initial SOC of the run, free "
                                                     f"(the first, {runs[0].name}, at the anchor)"))
    return fit


def _taus_of(theta) -> tuple:
    """theta = (log tau1, log tau2/tau1, ...): time constants kept ordered."""
    return tuple(float(v) for v in np.exp(np.cumsum(theta)))


def _theta_of(taus) -> np.ndarray:
    lt = np.log(np.asarray(taus, float))
    return np.concatenate([lt[:1], np.diff(lt)])


def _assemble(model, runs, k_ocv, k_r, nb, beta, sig, taus, pred, cov, x) -> BatteryFit:
    blocks = _blocks(k_ocv.size, k_r.size, nb)
    # a knot is measured when the data put weight on its column: a second's worth of samples
    # (OCV) or of current at 10 % of the peak (resistances)
    seconds = np.abs(x).sum(axis=0)
    peak = max(float(np.max(np.abs(np.concatenate([r.current for r in runs])))), 1e-9)
    tables = [beta[b] for b in blocks]
    est: list[Estimate] = []
    names = ["ocv", "r0_charge", "r0_discharge"] + [f"r{k}_{s}" for k in range(1, nb + 1)
                                                    for s in ("charge", "discharge")]
    units = ["V"] + ["ohm"] * (len(names) - 1)
    rate = 1.0 / uniform_step(runs[0].t)
    for name, unit, b in zip(names, units, blocks):
        axis = k_ocv if name == "ocv" else k_r
        for j, idx in enumerate(range(b.start, b.stop)):
            ref = rate if name == "ocv" else rate * MIN_CURRENT_C * peak
            measured = bool(seconds[idx] >= ref)
            est.append(Estimate(f"{name}@{axis[j]:.3f}", float(beta[idx]), unit,
                                float(beta[idx] - lsq.Z95 * sig[idx]), float(beta[idx] + lsq.Z95 * sig[idx]),
                                measured=measured,
                                note="" if measured else "not measured: set by the smoothness penalty",
                                at=float(axis[j])))
    n_lin = blocks[-1].stop
    for k in range(nb):
        # tau_k = exp(theta_0 + ... + theta_k): its log's sigma from the covariance of the partial sum
        c = np.zeros(cov.cov.shape[0])
        c[n_lin:n_lin + k + 1] = 1.0
        s_log = math.sqrt(max(c @ cov.cov @ c, 0.0))
        est.append(Estimate(f"tau{k + 1}", taus[k], "s", taus[k] * math.exp(-lsq.Z95 * s_log),
                            taus[k] * math.exp(lsq.Z95 * s_log)))
    from hevval.metrics.fit import fit_metrics

    pred_runs, start, metrics = {}, 0, {}
    for r in runs:
        p = pred[start:start + r.t.size]
        start += r.t.size
        pred_runs[r.name] = p
        metrics[r.name] = fit_metrics(r.voltage, p, dt=uniform_step(r.t))
    notes = [f"residual correlation: batches of {cov.batch} samples ({cov.n_batches} batches) for the intervals"]
    ident = Identified("battery", [r.name for r in runs], est, notes, train_metrics=metrics,
                       extra={"batch": cov.batch})
    r_tables = tables[3:]
    return BatteryFit(model=model, capacity=0.0, capacity_identified=False, coulombic_efficiency=1.0,
                      ocv_soc=k_ocv, ocv=tables[0], r_soc=k_r, r0_charge=tables[1], r0_discharge=tables[2],
                      r_charge=[r_tables[2 * k] for k in range(nb)],
                      r_discharge=[r_tables[2 * k + 1] for k in range(nb)], tau=list(taus),
                      identified=ident, prediction=pred_runs)


# -- as a vehicle-directory section ---------------------------------------------------

TABLE_FILE = "identified_battery.csv"
RC_FILE = "identified_battery_rc.csv"


def _full_range(axis, values, linear: bool, notes: list[str] | None = None):
    """The table on SOC 0..1: identified knots plus end knots, extrapolated linearly with the
    end segments' slope (OCV, so a run starting outside the trained range can still be
    placed on it) or held (resistances).  An OCV extrapolation that would not stay positive
    and rising is held instead, and said."""
    s, v = [float(x) for x in axis], [float(x) for x in values]
    lo_slope = (v[1] - v[0]) / (s[1] - s[0])
    hi_slope = (v[-1] - v[-2]) / (s[-1] - s[-2])
    if s[0] > 1e-9:
        first = v[0] - lo_slope * s[0] if linear else v[0]
        if linear and not (0 < first < v[0]):
            first = v[0]
            if notes is not None:
                notes.append("OCV below the trained SOC range held at its end value (the end slope does not "
                             "extrapolate to a positive, rising table)")
        v.insert(0, first)
        s.insert(0, 0.0)
    if s[-1] < 1 - 1e-9:
        last = v[-1] + hi_slope * (1 - s[-1]) if linear else v[-1]
        if linear and not last > v[-1]:
            last = v[-1]
            if notes is not None:
                notes.append("OCV above the trained SOC range held at its end value")
        v.append(last)
        s.append(1.0)
    return np.asarray(s), np.asarray(v)


def _positive(values, name: str, notes: list[str], floor: float = 0.0) -> np.ndarray:
    """Resistances the noise drove to or below ``floor`` are written as their smallest
    positive neighbour and said so (a vehicle file needs them positive)."""
    v = np.asarray(values, float).copy()
    bad = v <= floor
    if bad.any() and (~bad).any():
        v[bad] = np.min(v[~bad])
        notes.append(f"{name}: {int(bad.sum())} knot(s) identified <= {floor:g} ohm, written as {v[bad][0]:.4g} ohm")
    elif bad.all():
        raise HevvalInputError(name, "every knot identified <= 0 ohm: not identifiable from these runs")
    return v


def battery_output(fit: BatteryFit, runs: list[BatteryRun]) -> tuple[dict, dict]:
    """(sections, files) of the identified battery for :func:`hevval.identify.writer.write_vehicle_dir`."""
    notes = fit.identified.notes
    s_o, ocv = _full_range(fit.ocv_soc, fit.ocv, True, notes)
    tabs = {}
    for key, vals in (("r_charge_ohm", fit.r0_charge), ("r_discharge_ohm", fit.r0_discharge)):
        tabs[key] = _full_range(fit.r_soc, _positive(vals, f"R0 {key[2:-4]}", notes, 0.0), False)[1]
    s_r = _full_range(fit.r_soc, fit.r0_charge, False)[0]
    # one SOC axis for the main table: the OCV knots (resistances interpolated onto them)
    lines = ["soc,ocv_V,r_discharge_ohm,r_charge_ohm"]
    for s, v in zip(s_o, ocv):
        lines.append(f"{s:.4f},{v:.6f},{np.interp(s, s_r, tabs['r_discharge_ohm']):.6g},"
                     f"{np.interp(s, s_r, tabs['r_charge_ohm']):.6g}")
    files = {TABLE_FILE: "\n".join(lines) + "\n"}
    v_all = np.concatenate([r.voltage for r in runs])
    keys = {"model": fit.model, "table": TABLE_FILE, "capacity_Ah": fit.capacity / 3600.0,
            "coulombic_efficiency": fit.coulombic_efficiency,
            # operating limits are not identified: the range the runs covered stands in for them
            "soc_min": float(max(fit.ocv_soc[0], 0.0)), "soc_max": float(min(fit.ocv_soc[-1], 1.0)),
            "voltage_min_V": float(v_all.min()), "voltage_max_V": float(v_all.max())}
    if fit.tau:
        head = ["soc"] + [f"r{k}_{s}_ohm" for k in range(1, len(fit.tau) + 1) for s in ("charge", "discharge")]
        cols = []
        for k in range(len(fit.tau)):
            for s, vals in (("charge", fit.r_charge[k]), ("discharge", fit.r_discharge[k])):
                v = np.asarray(vals, float).copy()
                if np.any(v < 0):
                    notes.append(f"R{k + 1} {s}: {int(np.sum(v < 0))} knot(s) identified < 0 ohm, written as 0")
                    v = np.maximum(v, 0.0)
                cols.append(_full_range(fit.r_soc, v, False)[1])
        rows = [",".join([f"{s:.4f}"] + [f"{c[j]:.6g}" for c in cols]) for j, s in enumerate(s_r)]
        files[RC_FILE] = ",".join(head) + "\n" + "\n".join(rows) + "\n"
        keys["rc_table"] = RC_FILE
        for k, tau in enumerate(fit.tau):
            keys[f"tau{k + 1}_s"] = float(tau)
    notes.append("operating limits soc_min/soc_max and voltage_min_V/voltage_max_V are the range the runs "
                 "covered, not a rating")
    return {"battery": keys}, files
