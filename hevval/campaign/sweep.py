"""Parameter sweeps: a grid of vehicle parameters x drive cycles, one simulation per point.

A sweep file is TOML::

    cycles = ["ctcbc", "hwfet"]        # shipped names or CSV paths (relative to this file)
    vehicle = "my_bus"                 # optional vehicle directory (default: the reference bus)
    mu = "auto"                        # "auto" (charge-sustaining mu*, the default) or a number
    soc0 = 0.6

    [grid]                             # vehicle.toml keys as "section.key", in that file's units
    "battery.capacity_Ah" = [10, 11, 12]
    "body.mass_kg" = { start = 14000, stop = 18000, num = 5 }

Every combination of the grid values (the Cartesian product) is simulated on every cycle.
A variant is the base vehicle directory copied with its ``vehicle.toml`` edited as text (only
the named values change; comments and every other line stay), so the simulator reads it
through exactly the loader and checks a user's own edit would go through.  The task is a
pure function of (variant, settings) like a validation task, and its rows go into the same
kind of results table.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from hevval.core.errors import HevvalInputError, read_toml

OK, ERROR = "ok", "error"
SUMMARY_FIELDS = ("mu_star", "fuel_l_per_100km", "fuel_l_per_100km_soc_corrected", "soc0", "soc_final",
                  "distance_km", "rms_error_kmh", "max_error_kmh", "rms_error_all_kmh", "max_error_all_kmh",
                  "n_shifts", "n_engagements", "balance_relative")
ENERGY_FIELDS = ("motor_generated", "battery_stored", "battery_drawn", "motor_propelling", "fuel")  # Table 5


@dataclass(frozen=True)
class SweepSettings:
    vehicle: str  # base vehicle directory (absolute)
    mu: str = "auto"
    soc0: float = 0.6
    dt: float = 0.01
    params: tuple[str, ...] = ()  # the grid's keys, in file order
    fingerprint: str = field(default="", compare=False)


@dataclass(frozen=True)
class Sweep:
    settings: SweepSettings
    cycles: tuple[str, ...]
    points: tuple[tuple[float, ...], ...]  # one tuple of values per variant, in settings.params order

    def items(self) -> list[str]:
        """One task per variant x cycle, as a JSON string (tasks are plain data)."""
        return [json.dumps({"variant": i, "cycle": c, "values": list(v)})
                for i, v in enumerate(self.points) for c in self.cycles]

    @property
    def columns(self) -> dict[str, str]:
        cols = {"variant": "int64", "cycle": "string"}
        cols.update({f"param.{k}": "float64" for k in self.settings.params})
        cols.update({"status": "string", "reason": "string"})
        cols.update({k: "float64" for k in SUMMARY_FIELDS})
        cols.update({f"energy.{k}": "float64" for k in ENERGY_FIELDS})
        cols.update({"hevval_version": "string", "settings": "string"})
        return cols


def _values(path, key: str, spec) -> list[float]:
    if isinstance(spec, dict):
        if set(spec) != {"start", "stop", "num"}:
            raise HevvalInputError(path, f'[grid] "{key}": give a list or {{ start = .., stop = .., num = .. }}')
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= 10_000:
            raise HevvalInputError(path, f'[grid] "{key}": num must be an integer in 1..10000, got {num!r}')
        start, stop = spec["start"], spec["stop"]
        spec = [start + (stop - start) * i / (num - 1) for i in range(num)] if num > 1 else [start]
    if not isinstance(spec, list) or not spec:
        raise HevvalInputError(path, f'[grid] "{key}": give a non-empty list of numbers')
    out = []
    for v in spec:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise HevvalInputError(path, f'[grid] "{key}": values must be finite numbers, got {v!r}')
        out.append(float(v))
    return out


def _toml_keys(path: Path) -> set[str]:
    doc = read_toml(path, "vehicle file")
    return {f"{s}.{k}" for s, t in doc.items() if isinstance(t, dict) for k in t}


def load_sweep(path, vehicle: str | None = None) -> Sweep:
    """Read a sweep file; ``vehicle`` (a directory) overrides the file's own ``vehicle``."""
    from hevval.models.params import default_vehicle_dir
    from hevval.sim.cycles import load_cycle

    path = Path(path)
    doc = read_toml(path, "sweep file")
    unknown = sorted(set(doc) - {"cycles", "vehicle", "mu", "soc0", "grid"})
    if unknown:
        raise HevvalInputError(path, f"unknown key(s) {', '.join(unknown)} (known: cycles, vehicle, mu, soc0, grid)")
    cycles = doc.get("cycles")
    if not isinstance(cycles, list) or not cycles or not all(isinstance(c, str) for c in cycles):
        raise HevvalInputError(path, 'cycles: give a list of cycle names or CSV paths, e.g. ["ctcbc"]')
    resolved = []
    for c in cycles:
        p = (path.parent / c)
        resolved.append(str(p.resolve()) if c.endswith(".csv") else c)
        load_cycle(resolved[-1])  # an unknown cycle is exit 2 before anything runs
    veh = Path(vehicle) if vehicle else (path.parent / doc["vehicle"] if "vehicle" in doc else default_vehicle_dir())
    veh = veh.resolve()
    if not (veh / "vehicle.toml").is_file():
        raise HevvalInputError(veh, "vehicle directory without vehicle.toml")
    mu = str(doc.get("mu", "auto"))
    if mu != "auto":
        try:
            float(mu)
        except ValueError:
            raise HevvalInputError(path, f"mu must be \"auto\" or a number, got {mu!r}") from None
    soc0 = doc.get("soc0", 0.6)
    if isinstance(soc0, bool) or not isinstance(soc0, (int, float)) or not 0.0 < soc0 < 1.0:
        raise HevvalInputError(path, f"soc0 must be a number in (0, 1), got {soc0!r}")
    grid = doc.get("grid", {})
    if not isinstance(grid, dict) or not grid:
        raise HevvalInputError(path, '[grid] needs at least one "section.key" = [values]')
    known = _toml_keys(veh / "vehicle.toml") | _toml_keys(default_vehicle_dir() / "vehicle.toml")
    for key in grid:
        if key not in known:
            raise HevvalInputError(path, f'[grid] "{key}" is not a vehicle.toml key of {veh.name} '
                                         "(write it as \"section.key\")")
    values = [_values(path, k, v) for k, v in grid.items()]
    points = tuple(itertools.product(*values))
    if len(points) * len(resolved) > 100_000:
        raise HevvalInputError(path, f"{len(points) * len(resolved)} simulations: more than 100000 in one sweep")
    settings = SweepSettings(vehicle=str(veh), mu=mu, soc0=float(soc0), params=tuple(grid))
    from hevval.campaign.settings import _file_digest  # the same content hash as validation settings
    import hashlib

    h = hashlib.sha256(repr((settings.mu, settings.soc0, settings.dt, settings.params)).encode())
    for f in sorted(q for q in veh.rglob("*") if q.is_file()):
        h.update(f.relative_to(veh).as_posix().encode())
        _file_digest(h, f)
    settings = SweepSettings(**{**settings.__dict__, "fingerprint": h.hexdigest()})
    return Sweep(settings=settings, cycles=tuple(resolved), points=points)


def _toml_value(v: float) -> str:
    return repr(float(v))


def edit_vehicle_toml(text: str, values: dict[str, float]) -> str:
    """``text`` (a vehicle.toml) with each "section.key" set to its value; a key the file does
    not have is added at the end of its section (or in a new section)."""
    lines = text.splitlines()
    for dotted, v in values.items():
        section, _, key = dotted.rpartition(".")
        header = re.compile(r"^\s*\[\s*" + re.escape(section) + r"\s*\]\s*(#.*)?$")
        any_header = re.compile(r"^\s*\[")
        assign = re.compile(r"^(\s*" + re.escape(key) + r"\s*=\s*)([^#]*?)(\s*#.*)?$")
        start = next((i for i, l in enumerate(lines) if header.match(l)), None)
        if start is None:
            lines += ["", f"[{section}]", f"{key} = {_toml_value(v)}"]
            continue
        end = next((i for i in range(start + 1, len(lines)) if any_header.match(lines[i])), len(lines))
        for i in range(start + 1, end):
            m = assign.match(lines[i])
            if m:
                lines[i] = m.group(1) + _toml_value(v) + (m.group(3) or "")
                break
        else:
            lines.insert(end, f"{key} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


def _row(settings: SweepSettings, task: dict, status: str, reason: str | None = None, summary=None,
         energy=None) -> dict:
    from hevval import __version__
    row = {"variant": task["variant"], "cycle": Path(task["cycle"]).stem if task["cycle"].endswith(".csv")
           else task["cycle"], "status": status, "reason": reason, "hevval_version": __version__,
           "settings": settings.fingerprint}
    row.update({f"param.{k}": v for k, v in zip(settings.params, task["values"])})
    row.update({k: float(getattr(summary, k)) if summary is not None else math.nan for k in SUMMARY_FIELDS})
    row.update({f"energy.{k}": float(energy[k]) if energy is not None else math.nan for k in ENERGY_FIELDS})
    return row


def simulate_job(item: str, settings: SweepSettings) -> list[dict]:
    """Simulate one variant on one cycle; a variant the simulator refuses (cannot follow the
    cycle, a value out of range) is a row with the reason, not the end of the sweep."""
    from hevval.metrics.energy import energy_stats
    from hevval.sim.simulate import simulate

    task = json.loads(item)
    with tempfile.TemporaryDirectory(prefix="hevval-variant-") as tmp:
        veh = Path(tmp) / "vehicle"
        shutil.copytree(settings.vehicle, veh)
        toml = veh / "vehicle.toml"
        toml.write_text(edit_vehicle_toml(toml.read_text(), dict(zip(settings.params, task["values"]))))
        try:
            res = simulate(task["cycle"], vehicle=veh, soc0=settings.soc0, mu=settings.mu, dt=settings.dt)
        except HevvalInputError as e:
            return [_row(settings, task, ERROR, " ".join(str(e).replace(str(veh), "<variant>").split()))]
    run = res.run
    stats = energy_stats(run.t, run.data)
    return [_row(settings, task, OK, summary=res.summary, energy=stats.values)]
