"""Run-versus-run comparison: two runs of the same cycle (typically a
simulation and a bench run) on one time base, their lag, the paper's Table 5
energy statistics with errors, and fits of the control signals (Fig. 14).

Run A is the one under test (the simulation), run B the reference (the
bench): every Table-5 row carries the difference A − B in its own unit; the
relative error (A − B)/B is given for the totals (fuel, energies, distance),
not for a signed balance such as the SOC change, whose reference is close to
zero by design (the paper: "SOC is balanced for both simulation and
experiment") so that a relative error of it says nothing (-113 % for a
balance of -0.0008 against +0.007).  Fits take B as experiment X and A as
simulation Y, as in ``validate``.

Two runs of "the same cycle" that differ in duration or distance by more than
:data:`MISMATCH` are compared anyway, with a warning: their totals are not
comparable.
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass, field

import numpy as np

from hevval import __version__
from hevval.core.errors import HevvalInputError
from hevval.metrics.energy import QUANTITIES, EnergyStats, energy_stats, relative_error
from hevval.metrics.fit import FitMetrics, fit_metrics, lag_seconds
from hevval.core.run import Run
from hevval.core.units import DIESEL_DENSITY

#: the control signals of the paper's Fig. 14
CONTROL_SIGNALS = ("amt.gear_cmd", "engine.throttle", "motor.torque_cmd")
#: the channel the lag between two runs is estimated on, in order of preference
LAG_CHANNELS = ("vehicle.speed", "cycle.speed_ref", "engine.speed")
#: Table-5 quantities that are signed balances around zero: A − B only, no relative error
BALANCES = frozenset({"delta_soc"})
#: relative difference in duration or distance above which two runs are not the same cycle
MISMATCH = 0.05


@dataclass(frozen=True)
class EnergyRow:
    quantity: str
    unit: str
    description: str
    a: float
    b: float
    error_percent: float  # (A − B)/B in %; NaN for a balance (BALANCES) or B = 0
    difference: float = math.nan  # A − B in ``unit``


@dataclass(frozen=True)
class SignalFit:
    channel: str
    unit: str
    a: np.ndarray  # run A on the common time base
    b: np.ndarray  # run B
    metrics: FitMetrics


@dataclass(frozen=True)
class CompareResult:
    source_a: str | None
    source_b: str | None
    sha256_a: str | None
    sha256_b: str | None
    hevval_version: str
    created: str
    rate: float
    lag_s: float  # B lags A by this much; B was shifted back by it
    lag_channel: str | None
    t: np.ndarray
    energy: list[EnergyRow]
    fits: list[SignalFit]
    energy_a: EnergyStats
    energy_b: EnergyStats
    run_a: Run
    run_b: Run
    extras: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def row(self, quantity: str) -> EnergyRow:
        return next(r for r in self.energy if r.quantity == quantity)


def _shift(run: Run, samples: int, n: int) -> dict[str, np.ndarray]:
    return {k: v[samples:samples + n] for k, v in run.data.items()}


def compare(a: Run, b: Run, channels: tuple[str, ...] = (), fuel_density: float = DIESEL_DENSITY,
            max_lag_s: float = 10.0, align: bool = True) -> CompareResult:
    """Compare run ``a`` with reference run ``b`` (both at the same rate).

    The lag is estimated by cross-correlating the first channel of
    :data:`LAG_CHANNELS` both runs carry (within +-``max_lag_s``); with
    ``align`` the later run is shifted so the two line up, and both are cut
    to their common length.  Energy statistics are computed on each run as a
    whole (before alignment), since a cycle's totals do not depend on a time
    shift.
    """
    if abs(a.rate - b.rate) > 1e-6 * a.rate:
        raise ValueError(f"runs have different rates ({a.rate} and {b.rate} Hz); resample first")
    dt = 1.0 / a.rate
    lag_ch = next((c for c in LAG_CHANNELS if c in a and c in b), None)
    lag = 0.0
    if lag_ch is not None:
        n = min(len(a), len(b))
        lag = lag_seconds(a[lag_ch][:n], b[lag_ch][:n], dt, max_lag_s)
    # no lag where it is undefined (a constant channel): the runs are then compared unshifted
    k = int(round(lag / dt)) if align and math.isfinite(lag) else 0
    # positive lag: B is late; drop B's first k samples (negative: drop A's)
    ka, kb = (0, k) if k >= 0 else (-k, 0)
    n = min(len(a) - ka, len(b) - kb)
    da, db = _shift(a, ka, n), _shift(b, kb, n)
    t = a.t[:n]

    ea = energy_stats(a.t, a.data, fuel_density)
    eb = energy_stats(b.t, b.data, fuel_density)
    rows = [EnergyRow(q, unit, desc, ea[q], eb[q], math.nan if q in BALANCES else relative_error(ea[q], eb[q]),
                      ea[q] - eb[q]) for q, unit, desc in QUANTITIES]

    from hevval.core.channels import unit_of

    wanted = tuple(dict.fromkeys(CONTROL_SIGNALS + tuple(channels)))
    for c in channels:
        if c not in a or c not in b:
            where = " and ".join(s for s, r in (("A", a), ("B", b)) if c not in r)
            raise HevvalInputError(a.meta.source if c not in a else b.meta.source,
                                   f"channel '{c}' asked for comparison is missing from run {where}")
    fits = [SignalFit(c, unit_of(c) or "", da[c], db[c], fit_metrics(db[c], da[c], dt=dt, max_lag_s=max_lag_s))
            for c in wanted if c in da and c in db]
    return CompareResult(
        source_a=a.meta.source, source_b=b.meta.source, sha256_a=a.meta.sha256, sha256_b=b.meta.sha256,
        hevval_version=__version__, created=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        rate=a.rate, lag_s=k * dt if align else lag, lag_channel=lag_ch, t=t, energy=rows, fits=fits,
        energy_a=ea, energy_b=eb, run_a=Run.from_arrays(t, da, a.meta, a.kinds),
        run_b=Run.from_arrays(t, db, b.meta, b.kinds), warnings=_mismatch(a, b, ea, eb))


def _mismatch(a: Run, b: Run, ea: EnergyStats, eb: EnergyStats) -> tuple[str, ...]:
    """Warnings when A and B differ by more than :data:`MISMATCH` in duration or distance."""
    out = []
    for what, unit, va, vb in (("duration", "s", a.duration, b.duration),
                               ("distance", "km", ea["distance"], eb["distance"])):
        if math.isfinite(va) and math.isfinite(vb) and vb > 0 and abs(va - vb) > MISMATCH * vb:
            out.append(f"the runs differ in {what} by {100 * (va - vb) / vb:+.1f} % (A {va:.4g} {unit}, "
                       f"B {vb:.4g} {unit}): are they the same cycle? Their totals are not comparable")
    return tuple(out)


def compare_files(path_a, path_b, mapping_a=None, mapping_b=None, dbc=None, channels: tuple[str, ...] = (),
                  rate: float = 20.0, fuel_density: float = DIESEL_DENSITY) -> CompareResult:
    from hevval import ingest
    a = ingest.read(path_a, mapping=mapping_a, dbc=dbc, rate=rate)
    b = ingest.read(path_b, mapping=mapping_b, dbc=dbc, rate=rate)
    return compare(a, b, channels=channels, fuel_density=fuel_density)


def to_dict(r: CompareResult) -> dict:
    """JSON-able form (NaN as None)."""
    def clean(x):
        return None if isinstance(x, float) and not math.isfinite(x) else x

    return {
        "hevval_version": r.hevval_version, "created": r.created, "rate_hz": r.rate,
        "a": {"path": r.source_a, "sha256": r.sha256_a}, "b": {"path": r.source_b, "sha256": r.sha256_b},
        "lag_s": r.lag_s, "lag_channel": r.lag_channel,
        "fuel_density_kg_per_m3": r.energy_a.fuel_density,
        "energy": [{"quantity": e.quantity, "unit": e.unit, "description": e.description,
                    "a": clean(e.a), "b": clean(e.b), "difference": clean(e.difference),
                    "error_percent": clean(e.error_percent)} for e in r.energy],
        "warnings": list(r.warnings),
        "fits": [{"channel": f.channel, "unit": f.unit,
                  "metrics": {k: clean(v) for k, v in f.metrics.as_dict().items()}} for f in r.fits],
    }
