"""``hevval init LOG``: a mapping scaffolded from a log's own names and units.

The sources of a log -- CSV or Parquet columns, DBC signals of a CAN log (``Message.Signal``),
MF4 channels, MCAP ``topic.field`` paths -- are matched against the canonical channels
(:data:`hevval.core.channels.CHANNELS`) by their name and their unit:

* a name is split into words (``REESSCurrent`` -> reess, current; ``EEC1.EngSpeed`` -> eec, eng,
  speed; ``Speed_kmh`` -> speed, kmh); a channel is a candidate when a word names its quantity
  (:data:`RULES`: speed, torque, current, soc, ...) and no word names another subsystem's;
  a word naming its subsystem (engine, pack, reess, motor, ...) makes the guess stronger;
* the source's unit (the DBC's, the MF4's, a schema's, a ``[unit]`` or ``_unit`` in a column
  header) must have the channel's dimension: a torque in % is not ``engine.torque``; a guess
  without a known unit is weaker and its mapping entry says that the value is taken as SI;
* each source and each channel is used once, the most confident pairs first.

The confidence (0..0.9: a name is never proof) is the sum of what matched: 0.3 for the quantity,
0.2 for the subsystem (or the whole name of a channel that needs none, such as ``soc``), 0.4 for
a unit of the right dimension (0.1 when the source has no unit); below :data:`MIN_CONFIDENCE` no
guess is made.  Words that make a source a state or bookkeeping (mode, status, counter, ...) rule
it out.
Every guess is written with a comment saying what matched; the canonical channels not found and
the sources left over are listed at the end, and :func:`checks_status` says which of the
paper's six checks the mapping lets run and what each of the others lacks.

Sign: hevval's battery current (and power) is positive when charging (eq. (11)).  When the log
has a current and a voltage of the pack, the sign is taken from physics: the terminal voltage
rises with the charging current (V = OCV + R I, R > 0), so a source whose voltage falls as its
current rises counts discharge as positive and gets ``sign = -1``.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hevval.core.errors import HevvalInputError

MIN_CONFIDENCE = 0.5

#: words naming each subsystem (a word of another subsystem rules a channel out)
SUBSYSTEMS = {
    "engine": {"engine", "eng", "ice", "crank", "crankshaft", "diesel"},
    "motor": {"motor", "mot", "em", "emachine", "mg", "mg1", "mg2", "inverter", "traction", "drive"},
    "battery": {"battery", "batt", "bat", "pack", "hv", "reess", "ress", "ess", "bms", "cell"},
    "vehicle": {"vehicle", "veh", "wheel", "wheelbased", "road", "roller", "dyno", "actual", "car"},
    "cycle": {"schedule", "scheduled", "target", "ref", "reference", "cycle", "trace", "setpoint", "set"},
    "clutch": {"clutch", "clt"},
    "amt": {"gear", "gearbox", "transmission", "trans", "amt", "tcu"},
    "driver": {"pedal", "driver", "app"},
}

#: channel -> (words naming its quantity, words that must not be there, needs a subsystem word)
RULES = {
    "engine.speed": ({"speed", "spd", "rpm", "revs"}, {"vehicle", "wheel", "set", "cmd", "target", "ref"}, True),
    "engine.torque": ({"torque", "trq", "tq"}, {"percent", "reference", "cmd", "demand", "target", "friction"}, True),
    "engine.fuel_rate": ({"fuel", "fuelrate", "fuelflow"}, {"level", "temp", "pressure", "total", "economy"}, False),
    "engine.throttle": ({"throttle", "thr"}, {"cmd"}, False),
    "motor.speed": ({"speed", "spd", "rpm"}, {"vehicle", "wheel", "cmd"}, True),
    "motor.torque": ({"torque", "trq", "tq"}, {"cmd", "demand", "target", "limit", "max"}, True),
    "motor.electric_power": ({"power", "pwr"}, {"limit", "max"}, True),
    "battery.current": ({"current", "curr", "amp", "amps"}, {"limit", "max", "min", "cell"}, True),
    "battery.voltage": ({"voltage", "volt", "volts"}, {"limit", "max", "min", "cell", "aux"}, True),
    "battery.soc": ({"soc", "stateofcharge"}, {"limit", "max", "min", "cell", "display"}, False),
    "battery.power": ({"power", "pwr"}, {"limit", "max", "min"}, True),
    "clutch.position": ({"position", "pos", "stroke", "travel"}, {"cmd"}, True),
    "amt.gear": ({"gear", "currentgear"}, {"cmd", "ratio", "selected", "target", "requested"}, False),
    "amt.output_torque": ({"torque", "trq"}, {"cmd"}, True),
    "vehicle.speed": ({"speed", "spd", "velocity", "kmh", "kph", "mph"}, {"engine", "eng", "motor", "rpm"}, False),
    "vehicle.acceleration": ({"acceleration", "accel", "acc"}, {"pedal"}, True),
    "vehicle.distance": ({"distance", "odometer", "odo", "dist"}, {"total", "trip"}, False),
    "cycle.speed_ref": ({"speed", "spd"}, {"engine", "eng", "motor", "rpm"}, True),
    "driver.accel_pedal": ({"accelerator", "accel", "app", "pedal"}, {"brake"}, True),
    "driver.brake_pedal": ({"brake"}, {"torque", "pressure", "temp", "switch"}, False),
}
#: words that make a source a state, a flag or bookkeeping, never a physical signal
NOT_SIGNALS = {"mode", "status", "state", "flag", "switch", "counter", "crc", "checksum", "count", "alive", "valid",
               "qualifier", "error", "fault", "request", "req", "enable", "active"}
#: words that on their own name a unit (column headers like ``Speed_kmh``)
UNIT_WORDS = {"kmh": "km/h", "kph": "km/h", "mph": "mph", "rpm": "rpm", "ms": "m/s", "mps": "m/s", "nm": "N m",
              "kw": "kW", "gs": "g/s", "lh": "L/h", "pct": "%", "percent": "%", "degc": "degC", "a": "A", "v": "V"}
#: time columns, most likely first, and the time unit their name implies
TIME_NAMES = ("t", "time", "timestamp", "time_s", "zeit", "elapsed", "seconds", "logtime")


@dataclass(frozen=True)
class Source:
    """One signal of the log: its name as a mapping's ``source``, its unit ('' if none), and
    (when the log was read) its values and times [s]."""

    name: str
    unit: str = ""
    t: np.ndarray | None = None
    v: np.ndarray | None = None

    @property
    def rate(self) -> float | None:
        if self.t is None or self.t.size < 2 or self.t[-1] <= self.t[0]:
            return None
        return float((self.t.size - 1) / (self.t[-1] - self.t[0]))


@dataclass(frozen=True)
class Guess:
    channel: str
    source: Source
    confidence: float
    why: str
    unit: str | None  # the unit to write (None: the source's own, or SI when it has none)
    sign: int = 1
    sign_why: str = ""


@dataclass
class Scaffold:
    """What :func:`scaffold` found: the log's kind, its time column (CSV/Parquet), the guesses,
    the canonical channels not found and the sources not used."""

    path: Path
    kind: str
    sources: list[Source]
    guesses: list[Guess]
    time: dict = field(default_factory=dict)  # the [time] table, with "why"
    dbc: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def unused(self) -> list[Source]:
        used = {g.source.name for g in self.guesses}
        return [s for s in self.sources if s.name not in used]


# -- words and units -------------------------------------------------------------------------
def words(name: str) -> list[str]:
    """Lower-case words of a source name: camel case, separators and digits split
    (``EEC1.EngSpeed`` -> eec, eng, speed; ``REESSCurrent`` -> reess, current; ``S01PID0C_EngineRPM``
    -> s, pid, c, engine, rpm), with the whole name squeezed (``stateofcharge``) appended."""
    base = re.sub(r"\[[^\]]*\]|\([^)]*\)", " ", name)
    parts = re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|[0-9]+", base)
    out = [p.lower() for p in parts if not p.isdigit()]
    squeezed = "".join(out)
    return out + ([squeezed] if squeezed and squeezed not in out else [])


def unit_in_name(name: str) -> str:
    """A unit written in a column header: ``Speed [km/h]``, ``Speed (km/h)``, ``Speed_kmh``."""
    from hevval.core import units

    m = re.search(r"\[([^\]]+)\]|\(([^)]+)\)\s*$", name)
    if m:
        u = (m.group(1) or m.group(2)).strip()
        try:
            units.normalize(u)
            return u
        except units.UnitError:
            pass
    last = re.split(r"[_\s.\-]+", name.strip())[-1].lower() if re.search(r"[_\s.\-]", name) else ""
    return UNIT_WORDS.get(last, "")


def _dimension_ok(unit: str, channel: str) -> bool | None:
    """True if ``unit`` has ``channel``'s dimension, False if another, None if unknown."""
    from hevval.core import units
    from hevval.core.channels import unit_of

    if not unit:
        return None
    try:
        units.factor(unit, unit_of(channel), units.DIESEL_DENSITY)
        return True
    except units.UnitError:
        return False


# -- guessing --------------------------------------------------------------------------------
def _score(src: Source, channel: str) -> tuple[float, str] | None:
    sub = channel.partition(".")[0]
    qty, veto, needs_subject = RULES[channel]
    w = set(words(src.name))
    leaf = set(words(src.name.rpartition(".")[2]))  # the signal itself, without its message or topic
    hit = sorted(qty & leaf)
    if not hit or veto & leaf or NOT_SIGNALS & leaf:
        return None
    others = set().union(*(v for k, v in SUBSYSTEMS.items() if k != sub)) - SUBSYSTEMS.get(sub, set())
    mine = sorted(SUBSYSTEMS.get(sub, set()) & w)
    if channel in ("engine.speed", "motor.speed") and not mine and "rpm" not in hit:
        return None
    if others & w and not mine:
        return None
    score, why = 0.3, [f"name says {'/'.join(hit)}"]
    if mine:
        score += 0.2
        why.append(f"{sub} ({'/'.join(mine)})")
    elif not needs_subject:
        score += 0.2
    elif channel in ("engine.speed",) and "rpm" in hit:
        score += 0.1  # an rpm is most often the engine's
    else:
        return None
    ok = _dimension_ok(src.unit, channel)
    if ok is False:
        return None
    if ok:
        score += 0.4
        why.append(f"unit {src.unit}")
    else:
        score += 0.1
        why.append("no unit in the log")
    return score, ", ".join(why)


#: speeds a unit-less source may be in, tried in this order (the first plausible one is taken); mph is
#: not among them: a speed plausible in mph is plausible in km/h too (1.6 apart), the comment says so
SPEED_UNITS = ("m/s", "km/h")
MAX_ACCEL = 4.0  # [m/s^2] beyond what a road vehicle sustains on a test cycle (0.4 g)
MAX_SPEED = 70.0  # [m/s] 252 km/h


def _speed_unit(src: Source) -> tuple[str | None, str]:
    """The unit of a unit-less vehicle speed from its magnitudes: the first of :data:`SPEED_UNITS`
    in which the fastest speed and the 99.5th percentile of the 1 s speed changes are those of a
    road vehicle (<= :data:`MAX_SPEED`, <= :data:`MAX_ACCEL`)."""
    from hevval.core import units

    if src.t is None or src.v is None or src.t.size < 10 or src.t[-1] - src.t[0] < 5:
        return None, ""
    t, v = src.t, src.v
    ok = np.isfinite(v)
    t, v = t[ok], v[ok]
    grid = np.arange(t[0], t[-1], 1.0)
    if grid.size < 5:
        return None, ""
    vg = np.interp(grid, t, v)
    for u in SPEED_UNITS:
        f = units.factor(u, "m/s")
        top, acc = float(np.nanmax(np.abs(v))) * f, float(np.percentile(np.abs(np.diff(vg)), 99.5)) * f
        if top <= MAX_SPEED and acc <= MAX_ACCEL:
            return u, (f"unit {u} guessed from the magnitudes: up to {top:.1f} m/s, 1 s changes up to "
                       f"{acc:.2f} m/s^2 (p99.5) are a road vehicle's" + ("; mph would be too: check" if u == "km/h"
                                                                             else ""))
    return None, ""


def _guesses(sources: list[Source]) -> list[Guess]:
    pairs = []
    for i, s in enumerate(sources):
        for ch in RULES:
            got = _score(s, ch)
            if got is not None and got[0] >= MIN_CONFIDENCE:
                pairs.append((-got[0], i, ch, got[1]))
    pairs.sort()
    taken_src, taken_ch, out = set(), set(), []
    for neg, i, ch, why in pairs:
        s = sources[i]
        if s.name in taken_src or ch in taken_ch:
            continue
        taken_src.add(s.name)
        taken_ch.add(ch)
        unit = s.unit or None
        if unit is None and ch in ("vehicle.speed", "cycle.speed_ref"):
            unit, how = _speed_unit(s)
            why = f"{why}; {how}" if unit else why
        out.append(Guess(ch, s, round(-neg, 2), why, unit))
    return _signs(sorted(out, key=lambda g: list(RULES).index(g.channel)))


def _signs(guesses: list[Guess]) -> list[Guess]:
    """The sign of the battery current (and power) from the voltage's response (module docstring)."""
    by = {g.channel: g for g in guesses}
    volt = by.get("battery.voltage")
    out = []
    for g in guesses:
        if g.channel in ("battery.current", "battery.power") and volt is not None:
            slope = _response(g.source, volt.source)
            if slope is not None:
                sign = 1 if slope > 0 else -1
                why = (f"sign {sign:+d}: the voltage {'rises' if slope > 0 else 'falls'} as this source rises "
                       f"(dV/dx = {slope:.3g}); hevval's battery {g.channel.partition('.')[2]} is + when charging")
                g = Guess(g.channel, g.source, g.confidence, g.why, g.unit, sign, why)
        out.append(g)
    return out


def _response(x: Source, v: Source) -> float | None:
    """Least-squares slope of the voltage's steps on the source's steps (both on the source's
    times): the pack's resistance, with the sign of the source's convention."""
    if x.t is None or v.t is None or x.t.size < 20 or v.t.size < 20:
        return None
    vi = np.interp(x.t, v.t, v.v)
    dx, dv = np.diff(x.v), np.diff(vi)
    ok = np.isfinite(dx) & np.isfinite(dv)
    dx, dv = dx[ok], dv[ok]
    if dx.size < 10 or not np.any(dx):
        return None
    slope = float(np.dot(dx, dv) / np.dot(dx, dx))
    return slope if slope != 0 else None


# -- reading the sources ---------------------------------------------------------------------
def _kind(path: Path) -> str:
    from hevval.ingest import _suffix

    return _suffix(path)


def _time_column(path: Path, df) -> tuple[dict, list[str]]:
    """The [time] table of a table log: the column, its unit, and why."""
    import pandas as pd

    cands = []
    for c in df.columns:
        w = str(c).strip().lower()
        base = re.sub(r"[\s_\-]*(\[[^\]]*\]|\([^)]*\))?$", "", w)
        rank = next((k for k, n in enumerate(TIME_NAMES) if base == n or base.startswith(n + "_")), None)
        if rank is None and "time" in base:
            rank = len(TIME_NAMES)
        if rank is not None:
            cands.append((rank, c))
    notes = []
    for rank, c in sorted(cands, key=lambda x: x[0]):
        col = df[c]
        num = pd.to_numeric(col, errors="coerce")
        if num.notna().mean() > 0.99:
            d = np.diff(num.to_numpy(dtype=float))
            if np.any(d < 0):
                notes.append(f"column '{c}' goes back in time: not the time base")
                continue
            if np.any(d == 0):
                notes.append(f"column '{c}' repeats {int(np.sum(d == 0))} stamps: not chosen as the time base")
                continue
            unit = unit_in_name(str(c))
            low = str(c).lower()
            for suffix, u in (("_ms", "ms"), ("_us", "us"), ("_ns", "ns"), ("_s", "s")):
                if low.endswith(suffix) or f"[{u}]" in low or f"({u})" in low:
                    unit = u
            unit = unit if unit in ("s", "ms", "us", "ns") else "s"
            return {"source": str(c), "unit": unit, "why": f"numeric, increasing; unit {unit}"
                    + (" (from its name)" if unit_in_name(str(c)) or "_" in low else " (assumed)")}, notes
        try:
            from hevval.ingest.timebase import datetime_ns

            ns = datetime_ns(col, path, str(c))
        except Exception:  # noqa: BLE001 - not a date column: try the next candidate
            continue
        if np.all(np.diff(ns) > 0):
            return {"source": str(c), "unit": "datetime", "why": "date-time stamps, increasing"}, notes
        notes.append(f"column '{c}' holds repeated or decreasing date-times: not chosen as the time base")
    return {}, notes


def _table_sources(path: Path, kind: str) -> tuple[list[Source], dict, list[str]]:
    if kind == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        df = table.to_pandas()
        units = {f.name: (f.metadata or {}).get(b"unit", b"").decode("utf-8", "replace") for f in table.schema}
    else:
        from hevval.ingest.delimited import _read_columns, _start_time_line

        skip = 1 if _start_time_line(path) is not None else 0
        try:
            df = _read_columns(path, skiprows=skip)
        except Exception as e:  # noqa: BLE001 - pandas has many error types for a bad table
            raise HevvalInputError(path, f"not a readable CSV: {e}") from None
        units = {}
    time, notes = _time_column(path, df)
    t = None
    if time:
        from hevval.ingest.mapping import time_from_column

        t, _start = time_from_column(df[time["source"]], time["unit"], path)
        t = np.asarray(t, dtype=float)
    import pandas as pd

    out = []
    for c in df.columns:
        if time and c == time["source"]:
            continue
        v = pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float)
        if np.mean(np.isfinite(v)) < 0.5:
            continue  # text or mostly empty: not a signal
        out.append(Source(str(c), units.get(c) or unit_in_name(str(c)), t, v))
    return out, time, notes


def _read_sources(path: Path, dbc) -> tuple[str, list[Source], dict, list[str]]:
    kind = _kind(path)
    if kind in (".csv", ".parquet"):
        src, time, notes = _table_sources(path, kind)
        return kind, src, time, notes
    from hevval.ingest.survey import CAN_SUFFIXES, MDF_SUFFIXES, inspect_log

    if (kind in CAN_SUFFIXES or kind in MDF_SUFFIXES) and not dbc:
        rep = inspect_log(path)
        if rep.frames is not None:  # raw CAN frames (a CAN log, or MF4 bus logging)
            raise HevvalInputError(path, f"raw CAN frames ({rep.frames} frames, {len(rep.messages)} IDs): "
                                         "give the DBC(s) with --dbc so that the signals have names")
    from hevval import ingest

    raw, _ = ingest.read_raw(path, None, dbc)
    units = raw.extra.get("units", {})
    return kind, [Source(n, units.get(n, ""), s.t, s.v) for n, s in raw.signals.items()], {}, []


def scaffold(path: str | os.PathLike, dbc=None) -> Scaffold:
    """Read ``path`` (with ``dbc``, a DBC path or list of them, for raw CAN) and guess its mapping."""
    path = Path(path)
    dbcs = [Path(d) for d in ([dbc] if isinstance(dbc, (str, os.PathLike)) else (dbc or []))]
    kind, sources, time, notes = _read_sources(path, [str(d) for d in dbcs] or None)
    if not sources:
        raise HevvalInputError(path, "no numeric signal found to map")
    return Scaffold(path, kind, sources, _guesses(sources), time, dbcs, notes)


# -- what it lets run ------------------------------------------------------------------------
def checks_status(channels: set[str]) -> list[tuple[str, list[str], bool]]:
    """For each of the six checks: its name, the canonical channels it needs that ``channels``
    lacks, and whether ``--soc0`` would stand in for all of them (only an initial SOC missing)."""
    from hevval.validation.checks import CHECKS

    out = []
    for c in CHECKS:
        need = list(dict.fromkeys(n for n in (*c.inputs, *c.initial, c.output) if n not in channels))
        soc0 = bool(need) and need == ["battery.soc"] and "battery.soc" not in (*c.inputs, c.output)
        out.append((c.name, need, soc0))
    return out


# -- writing ---------------------------------------------------------------------------------
def _volume_flow(unit: str) -> bool:
    from hevval.core import units

    try:
        return units.si_unit(unit) == "m^3/s"
    except units.UnitError:
        return False


def _q(s: str) -> str:
    """``s`` as a TOML basic string: backslash, quote and every control character (U+007F too,
    which JSON leaves alone and TOML forbids) escaped."""
    out = []
    for ch in s:
        if ch in ('"', "\\"):
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _c(text: str) -> str:
    """Free text (a unit from a DBC) safe inside a TOML comment: control characters as \\xNN."""
    return "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in str(text))


def _relative(target: Path, folder: Path) -> str:
    try:
        return os.path.relpath(target.resolve(), folder.resolve())
    except ValueError:  # another drive
        return str(target.resolve())


def mapping_text(sc: Scaffold, out_dir: Path) -> str:
    """The mapping TOML of a :class:`Scaffold`, written for a file in ``out_dir``."""
    from hevval import __version__
    from hevval.core.channels import CHANNELS, unit_of

    lines = [f"# Mapping scaffolded by `hevval init {_c(sc.path.name)}` (hevval {__version__}).",
             "# Every channel below is a GUESS from the source's name and unit, with how sure it is (0..1):",
             "# check each one -- units and signs above all (hevval's battery current and power are",
             "# positive when CHARGING) -- before trusting a verdict.  docs/validate.md and the README's",
             "# 'Input formats and mapping files' say what each key means.", ""]
    if sc.time:
        lines += ["[time]", f"# guessed: {sc.time['why']}", f"source = {_q(sc.time['source'])}",
                  f"unit = {_q(sc.time['unit'])}", ""]
        lines[-4] = f"# guessed: {_c(sc.time['why'])}"
    elif sc.kind in (".csv", ".parquet"):
        lines += ["[time]", "# NO time column found: rows are taken at a fixed rate; set the rate or a source",
                  "rate_hz = 20", ""]
    for n in sc.notes:
        lines.append(f"# note: {_c(n)}")
    if sc.notes:
        lines.append("")
    if sc.dbc:
        lines += ["[can]", "dbc = [" + ", ".join(_q(_relative(d, out_dir)) for d in sc.dbc) + "]", ""]
    lines.append("[channels]")
    for g in sc.guesses:
        s = g.source
        rate = f", {s.rate:.3g} Hz" if s.rate else ""
        lines.append(f"# {g.channel} [{unit_of(g.channel)}] <- {_q(s.name)} "
                     f"[{_c(s.unit) or 'no unit'}{rate}]: confidence {g.confidence:.2f} ({_c(g.why)})")
        if g.unit is None and not s.unit:
            lines.append(f"#   the log gives no unit: taken as SI ({unit_of(g.channel)}); add unit = \"...\" if not")
        if g.sign_why:
            lines.append(f"#   {g.sign_why}")
        if g.channel == "engine.fuel_rate" and g.unit and _volume_flow(g.unit):
            lines.append("#   a volume flow: converted with the fuel density, 835 kg/m^3 (diesel) unless you add "
                         "density = ... (petrol about 745)")
        fields = [f"source = {_q(s.name)}"]
        if g.unit:
            fields.append(f"unit = {_q(g.unit)}")
        if g.sign != 1:
            fields.append(f"sign = {g.sign}")
        lines.append(f"{_q(g.channel)} = {{ {', '.join(fields)} }}")
    found = {g.channel for g in sc.guesses}
    lines += ["", "# -- canonical channels no source was found for (map them by hand if the log has them):"]
    missing = [n for n in RULES if n not in found]
    for k in range(0, len(missing), 4):
        lines.append("#   " + ", ".join(f"{n} [{CHANNELS[n].unit}]" for n in missing[k:k + 4]))
    unused = sc.unused
    lines.append(f"# -- sources of the log not mapped ({len(unused)}):")
    for s in unused[:200]:
        lines.append(f"#   {_q(s.name)}" + (f" [{_c(s.unit)}]" if s.unit else ""))
    if len(unused) > 200:
        lines.append(f"#   ... and {len(unused) - 200} more (hevval inspect lists them all)")
    lines += ["", "# -- what the paper's six checks need (Table 2) and which this mapping lets run:"]
    for name, need, soc0 in checks_status(found):
        state = "runs" if not need else ("runs with --soc0 VALUE|ocv (no SOC in the log)" if soc0
                                         else "skipped: needs " + ", ".join(need))
        lines.append(f"#   {name}: {state}")
    return "\n".join(lines) + "\n"


def write_mapping(log, out, dbc=None) -> Scaffold:
    """Scaffold the mapping of ``log`` and write it to ``out`` (atomically; an existing file is refused)."""
    from hevval.core.atomic import write_text

    out = Path(out)
    if out.exists() or out.is_symlink():
        raise HevvalInputError(out, "already exists; hevval init never replaces a mapping (name a new file)")
    sc = scaffold(log, dbc)
    write_text(out, mapping_text(sc, out.parent))
    return sc
