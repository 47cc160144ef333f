"""Drive cycles: the shipped ones (``datasets/cycles/``) and user CSV files.

A cycle is a speed trace V_ref(t) [m/s] on increasing times [s].  Shipped
cycles are 1 Hz CSV files with columns ``time_s,speed_kmh`` (provenance in
``datasets/cycles/README.md``).  A user cycle is any CSV with a time column
and a speed column whose unit is in its name: ``time_s`` (or ``t``/``time``,
seconds) and one of ``speed_kmh``, ``speed_mps``/``speed_ms``, ``speed_mph``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hevval.core.errors import HevvalInputError

#: shipped cycle names -> (file, display name)
SHIPPED = {
    "ctcbc": ("ctcbc.csv", "China typical city bus cycle (CTCBC)"),
    "ece15": ("ece15.csv", "ECE-15 urban (UN R83 part 1)"),
    "manhattan": ("manhattan.csv", "Manhattan bus cycle (WVU)"),
    "wvu_interstate": ("wvu_interstate.csv", "WVU Interstate"),
    "hwfet": ("hwfet.csv", "EPA highway fuel economy test (HWFET)"),
}
_ALIASES = {"ece": "ece15", "ece-15": "ece15", "wvu": "wvu_interstate", "wvu-interstate": "wvu_interstate",
            "wvuinter": "wvu_interstate", "china": "ctcbc"}

_SPEED_UNITS = {"speed_kmh": 1 / 3.6, "speed_kph": 1 / 3.6, "speed_mps": 1.0, "speed_ms": 1.0,
                "speed_m_s": 1.0, "speed_mph": 0.44704}
_TIME_COLS = ("time_s", "t", "time", "t_s")


def cycles_dir() -> Path:
    from hevval.core.resources import cycles_dir as shipped

    return shipped()


@dataclass(frozen=True)
class Cycle:
    """A drive cycle: ``t`` [s] from 0, ``v`` [m/s] >= 0."""

    name: str
    t: np.ndarray
    v: np.ndarray
    source: str | None = None

    @property
    def duration(self) -> float:
        """[s]"""
        return float(self.t[-1] - self.t[0])

    @property
    def distance(self) -> float:
        """Trapezoidal integral of V dt [m]."""
        return float(np.sum(0.5 * (self.v[1:] + self.v[:-1]) * np.diff(self.t)))

    @property
    def max_speed(self) -> float:
        """[m/s]"""
        return float(self.v.max())

    @property
    def mean_speed(self) -> float:
        """Distance / duration including stops [m/s]."""
        return self.distance / self.duration

    @property
    def mean_driving_speed(self) -> float:
        """Mean speed over intervals that are not both-ends standstill [m/s]."""
        dt = np.diff(self.t)
        moving = ~((self.v[1:] == 0) & (self.v[:-1] == 0))
        return self.distance / float(dt[moving].sum())

    def stats(self) -> dict:
        """Duration [s], distance [km], max and mean speed [km/h] (the units of the published tables)."""
        return {"name": self.name, "duration_s": self.duration, "distance_km": self.distance / 1000.0,
                "max_speed_kmh": self.max_speed * 3.6, "mean_speed_kmh": self.mean_speed * 3.6,
                "mean_driving_speed_kmh": self.mean_driving_speed * 3.6}


def _parse(path: Path, name: str) -> Cycle:
    # the stdlib csv module: a cycle is two columns, and this keeps pandas out of the
    # start-up path of a simulation
    import csv

    if not path.exists():
        raise HevvalInputError(path, "cycle file not found")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = [r for r in csv.reader(line for line in f if not line.lstrip().startswith("#")) if r]
    except (UnicodeDecodeError, csv.Error) as e:
        raise HevvalInputError(path, f"not a readable cycle CSV: {e}") from None
    if not rows:
        raise HevvalInputError(path, "empty cycle file")
    header = [c.strip() for c in rows[0]]
    cols = {c.lower(): i for i, c in enumerate(header)}
    tcol = next((c for c in _TIME_COLS if c in cols), None)
    scol = next((c for c in _SPEED_UNITS if c in cols), None)
    if tcol is None or scol is None:
        raise HevvalInputError(path, "a cycle needs a time column (time_s) and a speed column with its unit "
                                     f"({', '.join(_SPEED_UNITS)}); has: {', '.join(header)}")
    data = rows[1:]
    if len(data) < 2:
        raise HevvalInputError(path, "a cycle needs at least 2 rows")
    out = []
    for col, what in ((tcol, "time"), (scol, "speed")):
        j = cols[col]
        x = np.empty(len(data))
        for i, r in enumerate(data):
            cell = r[j].strip() if j < len(r) else ""
            try:
                x[i] = float(cell)
            except ValueError:
                x[i] = np.nan
            if not np.isfinite(x[i]):
                raise HevvalInputError(path, f"{what} column '{header[j]}' is missing, non-numeric or not finite "
                                             f"at data row {i + 1} ({cell!r})")
        out.append(x)
    t, v = out[0], out[1] * _SPEED_UNITS[scol]
    if np.any(v < 0):
        i = int(np.argmax(v < 0))
        raise HevvalInputError(path, f"negative speed {out[1][i]:g} at data row {i + 1} (t = {t[i]:g} s)")
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise HevvalInputError(path, f"time not increasing at data row {i + 2} ({t[i]:g} -> {t[i + 1]:g} s)")
    return Cycle(name=name, t=t - t[0], v=v, source=str(path))


def load_cycle(spec: str | os.PathLike) -> Cycle:
    """A shipped cycle by name (``ctcbc``, ``ece15``, ``manhattan``, ``wvu_interstate``, ``hwfet``)
    or a user cycle from a CSV path.  Bad input raises :class:`HevvalInputError`."""
    s = os.fspath(spec)
    key = _ALIASES.get(s.lower(), s.lower())
    if key in SHIPPED:
        return _parse(cycles_dir() / SHIPPED[key][0], key)
    p = Path(s)
    if p.suffix.lower() == ".csv" or p.exists():
        return _parse(p, p.stem)
    raise HevvalInputError(None, f"unknown cycle '{s}' (shipped: {', '.join(SHIPPED)}; or give a CSV path)")


def shipped_cycles() -> list[Cycle]:
    return [load_cycle(k) for k in SHIPPED]
