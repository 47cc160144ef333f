"""Generic report sections: tables and time-series plots that the HTML and
Rerun reporters draw without knowing what they mean.

A command whose result is more than a :class:`~hevval.validation.result.ValidationResult`
(``hevval compare``: the Table-5-like energy table and the control-signal
overlays of Fig. 14) describes the extra parts as :class:`Section` objects and
passes them to ``html.write(result, path, sections=...)`` and
``rerun.write(result, path, sections=...)``.  Values are in SI units (those of
:mod:`hevval.core.channels`); the reporters convert for display.  Building sections
is the caller's job and involves no metric computation here either: a section
only carries numbers already computed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

EXPERIMENT, SIMULATION, RESIDUAL = "experiment", "simulation", "residual"


@dataclass(frozen=True, eq=False)
class Series:
    """One line of a plot; ``role`` picks its colour (experiment, simulation, residual or other)."""

    name: str
    values: np.ndarray  # SI unit of the plot
    role: str = ""


@dataclass(frozen=True, eq=False)
class Plot:
    """Series over a common time axis ``t`` [s], all in the SI ``unit``."""

    key: str  # unique within its section, used in HTML ids and Rerun entity paths
    title: str
    quantity: str  # axis label without unit, e.g. "engine torque"
    unit: str  # SI unit of the values ("1" for dimensionless)
    t: np.ndarray
    series: tuple[Series, ...]
    step: bool = False  # discrete signals (gears, states): draw as steps


@dataclass(frozen=True)
class Table:
    """A table of already computed numbers; cells are str, int, float (shown with 4 significant digits) or None."""

    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple, ...]
    note: str | None = None


@dataclass(frozen=True)
class Section:
    key: str
    title: str
    text: str = ""  # plain text, shown as a paragraph
    tables: tuple[Table, ...] = ()
    plots: tuple[Plot, ...] = ()


_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def slug(name: str) -> str:
    """``name`` made safe for an HTML id and a Rerun entity path part."""
    return _SAFE.sub("_", name).strip("_") or "x"


def _name(path) -> str:
    from pathlib import Path

    return Path(path).name if path else "?"


def is_compare_result(result) -> bool:
    """True for a :class:`hevval.validation.compare.CompareResult` (duck-typed: no import of the compare module)."""
    return result is not None and all(hasattr(result, k) for k in ("energy", "fits", "source_a", "source_b"))


def compare_sections(r) -> tuple[str, list[tuple[str, str]], list[Section]]:
    """Title, provenance rows and sections of a comparison (``hevval compare``): the
    Table-5-like energy table, the control-signal fit table and their overlays (Fig. 14).
    Run B is the reference (drawn as the experiment), run A the run under test."""
    from hevval.core.channels import DISCRETE, kind_of

    dur = float(r.t[-1] - r.t[0]) if len(r.t) else 0.0
    title = f"hevval compare: {_name(r.source_a)} against {_name(r.source_b)}"
    provenance = [("run A (under test)", r.source_a), ("SHA-256 of A", r.sha256_a),
                  ("run B (reference)", r.source_b), ("SHA-256 of B", r.sha256_b),
                  ("hevval version", r.hevval_version), ("date (UTC)", r.created),
                  ("time base", f"{r.rate:g} Hz, {dur:.1f} s after alignment, {len(r.t)} samples"),
                  ("lag of B behind A", f"{r.lag_s:+.3f} s (on {r.lag_channel or 'no common speed channel'})"),
                  ("fuel density", f"{r.energy_a.fuel_density:g} kg/m³")]
    energy = Table("Energy statistics (as Table 5)", ("quantity", "unit", "A", "B (reference)", "A − B", "error %"),
                   tuple((e.description, e.unit, e.a, e.b, e.difference, e.error_percent) for e in r.energy),
                   note="error = (A − B) / B, none for a signed balance (SOC change) whose reference is near "
                        "zero; totals over each whole run, before alignment"
                        + "".join(f". Warning: {w}" for w in r.warnings))
    fits = Table("Control signals: A against B", ("channel", "unit", "n", "slope a", "offset b", "R²", "SDFE",
                                                  "RMSE", "FIT %", "lag s"),
                 tuple((f.channel, f.unit or "-", f.metrics.n, f.metrics.slope, f.metrics.offset, f.metrics.r2,
                        f.metrics.sdfe, f.metrics.rmse, f.metrics.fit_percent, f.metrics.lag_s) for f in r.fits),
                 note="X = B (reference), Y = A; SI units")
    plots = tuple(Plot(key=f.channel, title=f"{f.channel}: A and B over time", quantity=f.channel,
                       unit=f.unit or "1", t=np.asarray(r.t, dtype=float),
                       series=(Series("B (reference)", f.b, EXPERIMENT), Series("A (under test)", f.a, SIMULATION)),
                       step=kind_of(f.channel) == DISCRETE) for f in r.fits)
    return title, provenance, [Section("energy", "Energy statistics (as Table 5)", tables=(energy,)),
                               Section("control", "Control signals (as Fig. 14)", tables=(fits,), plots=plots)]
