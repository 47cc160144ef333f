"""Generic report sections: tables and time-series plots that the HTML and
Rerun reporters draw without knowing what they mean.

A command whose result is more than a :class:`~hevval.result.ValidationResult`
(``hevval compare``: the Table-5-like energy table and the control-signal
overlays of Fig. 14) describes the extra parts as :class:`Section` objects and
passes them to ``html.write(result, path, sections=...)`` and
``rerun.write(result, path, sections=...)``.  Values are in SI units (those of
:mod:`hevval.channels`); the reporters convert for display.  Building sections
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
