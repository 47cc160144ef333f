"""Mapping files: how a source layout becomes canonical channels.

A mapping is a TOML file.  Every format uses the same one; only the *source
names* differ by format (a CSV column, an MCAP ``topic.field`` path, a CAN
``Message.Signal``, an MDF channel name)::

    [time]
    source = "Time_ms"        # CSV: the time column (default "t")
    unit = "ms"               # s (default), ms, us, ns; or "datetime" for ISO stamps
    # rate_hz = 20            # instead of a column: time = row index / rate
    # timezone = "Europe/Berlin"  # IANA zone of date-time stamps written without one (default UTC)
    # duplicates = "error"    # repeated stamps: "error" (default), "first", "last" or "mean"

    [channels]
    "engine.speed"    = { source = "EngSpeed", unit = "rpm" }
    "vehicle.speed"   = { source = "VehSpd", unit = "km/h" }
    "battery.current" = { source = "PackCurrent", unit = "A", sign = -1 }  # logger: + = discharge
    "engine.fuel_rate" = { source = "FuelFlow", unit = "L/h", density = 832.0 }
    "amt.gear"        = { source = "GearActual", kind = "discrete" }

Keys per channel: ``source`` (required), ``unit`` (default: the source's own
unit -- the DBC signal's, the MF4 channel's, the Parquet field's ``unit``
metadata -- and SI only where the source has none; a ``unit`` of another
dimension than the source's is an error unless ``override_source_unit = true``,
for files whose unit is wrong),
``sign`` (+1 or -1), ``scale`` and ``offset`` (applied to the raw value before
the unit: ``(raw * scale + offset)``, for raw counts), ``kind``
(``continuous``/``discrete``, for channels outside the canonical table) and
``density`` [kg/m^3] for volume-to-mass fuel flows (default
:data:`hevval.core.units.DIESEL_DENSITY`) and ``custom = true`` for a channel
name of your own that is one typo away from a canonical one (``battery.curent``
is refused as the typo it almost always is).

Nothing is forgiven silently: an unknown table or key anywhere in the file
(``[channel]``, ``[time] rate``) is exit 2 naming it and the nearest valid key
(:data:`SPEC`, :func:`hevval.core.schema.check_keys`).

Format-specific sections (``[mcap]``, ``[can]``, ...) are kept in
:attr:`Mapping.sections` for the reader that needs them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hevval.core import units
from hevval.core.channels import CHANNELS, CONTINUOUS, DISCRETE, unit_of
from hevval.core.errors import HevvalInputError, excerpt, read_toml
from hevval.ingest.raw import RawLog
from hevval.core.run import Signal
from hevval.core.schema import ANY, check_keys, nearest, number

TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
#: what ``[time] duplicates`` may say: how rows with a repeated time stamp are treated
DUPLICATE_POLICIES = ("error", "first", "last", "mean")
#: keys of one ``[channels]`` entry
CHANNEL_KEYS = ("source", "unit", "sign", "scale", "offset", "kind", "density", "override_source_unit", "custom")
#: every table and key a mapping may hold (``None``: any value; ``ANY``: any key), for every
#: format's reader: the ``[can]`` and ``[mcap]`` sections are checked here too
SPEC = {
    "time": {"source": None, "unit": None, "rate_hz": None, "timezone": None, "duplicates": None},
    "channels": {ANY: None},  # each entry is checked with its own message (CHANNEL_KEYS)
    "can": {"dbc": None, "buses": {ANY: None}, "j1939": None, "j1939_source_address": None,
            "isotp": {"pairs": None}},
    "mcap": {"topics": None},
}


@dataclass(frozen=True)
class ChannelMap:
    channel: str
    source: str
    unit: str | None = None
    sign: float = 1.0
    scale: float = 1.0
    offset: float = 0.0
    kind: str | None = None
    density: float = units.DIESEL_DENSITY
    override_source_unit: bool = False


@dataclass(frozen=True)
class UnitUse:
    """How one mapped channel's unit was decided: ``found`` is the source's own
    unit string ('' for none), ``used`` the unit converted from (None: taken
    as SI), ``to`` the SI unit, ``by`` "mapping", "source" or "taken as SI"."""

    found: str
    used: str | None
    to: str | None
    by: str


@dataclass(frozen=True)
class Mapping:
    channels: tuple[ChannelMap, ...] = ()
    time_source: str | None = None
    time_unit: str = "s"
    time_rate: float | None = None
    path: str | None = None
    sections: dict = field(default_factory=dict)
    time_zone: str | None = None  # IANA zone of naive date-time stamps (None: UTC)
    time_duplicates: str = "error"  # one of DUPLICATE_POLICIES

    def for_channel(self, name: str) -> ChannelMap | None:
        return next((c for c in self.channels if c.channel == name), None)

    @property
    def sources(self) -> list[str]:
        return [c.source for c in self.channels]


def load(path: str | os.PathLike) -> Mapping:
    """Read and check a mapping file; errors name the file and the offending key."""
    return from_dict(read_toml(path, "mapping file"), path=str(path))


def from_dict(doc: dict, path: str | None = None) -> Mapping:
    def bad(what):
        return HevvalInputError(path, what)

    for name in ("time", "channels"):
        if name in doc and not isinstance(doc[name], dict):
            raise bad(f"[{name}] must be a table")
    check_keys(path, doc, SPEC)
    time = doc.get("time", {})
    time_unit = time.get("unit", "s")
    if not isinstance(time_unit, str) or (time_unit not in TIME_UNITS and time_unit != "datetime"):
        raise bad(f"[time] unit {excerpt(repr(time_unit))} unknown (use s, ms, us, ns or datetime)")
    rate = time.get("rate_hz")
    if rate is not None:
        from hevval.core.limits import MAX_RATE

        rate = number(path, "[time] rate_hz", rate, 0.0, MAX_RATE.value, lo_open=True)
    zone = time.get("timezone")
    if zone is not None:
        from hevval.ingest.timebase import check_zone

        zone = check_zone(path, zone)
        if time_unit != "datetime":
            raise bad(f"[time] timezone applies to date-time stamps (unit = \"datetime\"), not to unit "
                      f"'{time_unit}': numeric times are counted from their own origin")
    dups = time.get("duplicates", "error")
    if dups not in DUPLICATE_POLICIES:
        near = nearest(str(dups), DUPLICATE_POLICIES)
        raise bad(f"[time] duplicates = {excerpt(repr(dups))}: expected one of "
                  f"{', '.join(repr(p) for p in DUPLICATE_POLICIES)} - did you mean '{near}'?")

    chans = []
    table = doc.get("channels", {})
    for name, spec in table.items():
        if isinstance(spec, str):
            spec = {"source": spec}
        if not isinstance(spec, dict) or "source" not in spec:
            raise bad(f"channel '{name}': needs a 'source'")
        if not isinstance(spec["source"], str):
            raise bad(f'channels."{name}".source: expected a signal name (a string), got {excerpt(repr(spec["source"]))}')
        unknown = [k for k in spec if k not in CHANNEL_KEYS]
        if unknown:
            k = unknown[0]
            raise bad(f"channel '{name}': unknown key '{excerpt(str(k))}' (known: {', '.join(CHANNEL_KEYS)}) "
                      f"- did you mean '{nearest(str(k), CHANNEL_KEYS)}'?")
        unit = spec.get("unit")
        target = unit_of(name)
        if unit is not None:
            try:
                if target is not None:
                    units.factor(unit, target)
                else:
                    units.si_unit(unit)
            except units.UnitError as e:
                raise bad(f"channel '{name}': {e}") from None
        sign = spec.get("sign", 1)
        if sign not in (1, -1):
            raise bad(f"channel '{name}': sign must be 1 or -1, got {sign!r}")
        kind = spec.get("kind")
        if kind not in (None, CONTINUOUS, DISCRETE):
            raise bad(f"channel '{name}': kind must be '{CONTINUOUS}' or '{DISCRETE}'")
        if "." not in name:
            raise bad(f"channel '{name}': canonical names look like 'subsystem.quantity'")
        custom = spec.get("custom", False)
        if not isinstance(custom, bool):
            raise bad(f"channel '{name}': custom must be true or false")
        _check_channel_name(path, name, custom)
        override = spec.get("override_source_unit", False)
        if not isinstance(override, bool) or (override and unit is None):
            raise bad(f"channel '{name}': override_source_unit must be true or false, and needs a unit")
        key = f'channels."{name}".'
        chans.append(ChannelMap(
            channel=name, source=str(spec["source"]), unit=unit, sign=float(sign),
            scale=number(path, key + "scale", spec.get("scale", 1.0)),
            offset=number(path, key + "offset", spec.get("offset", 0.0)), kind=kind,
            density=number(path, key + "density", spec.get("density", units.DIESEL_DENSITY), 0.0, 1e5, lo_open=True),
            override_source_unit=override,
        ))
    source = time.get("source")
    if source is not None and not isinstance(source, str):
        raise bad(f"[time] source: expected a column name (a string), got {excerpt(repr(source))}")
    sections = {k: v for k, v in doc.items() if k not in ("time", "channels")}
    return Mapping(channels=tuple(chans), time_source=source, time_unit=time_unit,
                   time_rate=None if rate is None else float(rate), path=path, sections=sections,
                   time_zone=zone, time_duplicates=dups)


def _check_channel_name(path, name: str, custom: bool) -> None:
    """A channel name that is not canonical but one typo (:func:`~hevval.core.schema.edit_distance`
    1) from a canonical one is refused unless declared ``custom = true``: mapped as written it
    would become a channel no check reads, and the check that needs the real one is skipped."""
    if name in CHANNELS:
        if custom:
            raise HevvalInputError(path, f"channel '{name}': custom = true, but '{name}' is a canonical channel")
        return
    if custom:
        return
    from hevval.core.schema import edit_distance

    close = sorted(c for c in CHANNELS if edit_distance(name, c) == 1)
    if close:
        raise HevvalInputError(path, f"channel '{name}' is one typo from the canonical '{close[0]}': fix the name, "
                                     f"or declare a channel of your own with custom = true")


def unit_use(c: ChannelMap, found: str | None, where) -> UnitUse:
    """The unit to convert channel ``c`` from, given the source's own unit
    string ``found``; exit-2 errors name the channel, the source and both units."""
    target = unit_of(c.channel)
    found = found or ""
    try:
        src = units.normalize(found)
    except units.UnitError:
        src = None
        if c.unit is None:
            raise HevvalInputError(where, f"channel '{c.channel}': source '{c.source}' has the unit '{found}', "
                                          "which hevval does not know; give unit = ... in the mapping") from None
    if c.unit is not None:
        if src is not None and not c.override_source_unit and units.si_unit(src) != units.si_unit(c.unit):
            raise HevvalInputError(where, f"channel '{c.channel}': the mapping says unit '{c.unit}' "
                                          f"({units.si_unit(c.unit)}) but source '{c.source}' is in '{found}' "
                                          f"({units.si_unit(src)}); fix the unit, or set override_source_unit = "
                                          "true if the source's unit is wrong")
        return UnitUse(found, c.unit, target or units.si_unit(c.unit), "mapping")
    if src is None:
        return UnitUse(found, None, target, "taken as SI")
    try:
        if target is not None:
            units.factor(src, target, c.density)
    except units.UnitError:
        raise HevvalInputError(where, f"channel '{c.channel}' is in {target} but source '{c.source}' is in "
                                      f"'{found}' ({units.si_unit(src)}); map another source, or give unit and "
                                      "override_source_unit = true if the source's unit is wrong") from None
    return UnitUse(found, src, target or units.si_unit(src), "source")


def apply(raw: RawLog, mapping: Mapping | None, path: str | os.PathLike | None = None,
          unit_uses: dict[str, UnitUse] | None = None) -> dict[str, Signal]:
    """Canonical signals from a raw log.

    Without a mapping the log is taken to be in the native layout: every signal
    keeps its name (canonical names are expected; others pass through as extra
    channels).  With a mapping, mapped signals are renamed and converted to SI,
    canonical names the mapping does not override pass through, and other
    source signals are dropped.  ``unit_uses``, when given, receives per
    mapped channel how its unit was decided (:func:`unit_use`).
    """
    if mapping is None:
        return dict(raw.signals)
    out: dict[str, Signal] = {}
    targeted = {c.channel for c in mapping.channels}
    used = set()
    for c in mapping.channels:
        s = raw.signals.get(c.source)
        if s is None:
            # every name the file holds (a reader may have decoded only the mapped ones), nearest first
            names = raw.extra.get("columns") or list(raw.signals)
            have = closest_names(c.source, names) if names else "nothing readable"
            raise HevvalInputError(mapping.path or path,
                                   f"channel '{c.channel}': source signal '{c.source}' not in {path} (it has: {have})")
        use = unit_use(c, raw.extra.get("units", {}).get(c.source), mapping.path or path)
        if unit_uses is not None:
            unit_uses[c.channel] = use
        v = s.v * c.scale + c.offset
        if use.used is not None:
            v = units.to_si(v, use.used, unit_of(c.channel), c.density)
        out[c.channel] = Signal(s.t, c.sign * v, c.kind or s.kind)
        used.add(c.source)
    for name, s in raw.signals.items():
        if name in CHANNELS and name not in targeted and name not in used:
            out[name] = s
    return out


def time_from_column(values, unit: str, path, zone: str | None = None) -> tuple[np.ndarray, float | None]:
    """Seconds from a time column in ``unit``; returns (t [s], POSIX start or None).

    Numeric times are kept as given (their origin may be anything); ISO date
    strings (``unit = "datetime"``) become seconds from the first stamp, stamps
    without a zone read as wall-clock times of ``zone`` (None: UTC).
    """
    if unit == "datetime":  # integer ns whatever pandas' datetime resolution
        from hevval.ingest.timebase import datetime_ns, seconds_from_ns

        return seconds_from_ns(datetime_ns(values, path, getattr(values, "name", None) or "time", zone))
    return np.asarray(values, dtype=float) * TIME_UNITS[unit], None


def closest_names(word: str, names, limit: int = 12) -> str:
    """``names`` as a list for a message, those most like ``word`` first (a missing
    column's hint: the one meant is usually first)."""
    from hevval.core.schema import _abbreviates, edit_distance

    w = word.lower()

    def score(n: str):
        c = str(n).lower()
        if w and (w in c or c in w):
            return 0, abs(len(c) - len(w))
        return (1 if _abbreviates(w, c) or _abbreviates(c, w) else 2), edit_distance(w, c)

    names = sorted(dict.fromkeys(str(n) for n in names), key=score)
    return ", ".join(excerpt(n, 60) for n in names[:limit]) + (f" ... ({len(names)} in all)" if len(names) > limit else "")
