"""Raw CAN logs (candump ``.log``, Vector ``.asc``/``.blf``, PEAK ``.trc``) decoded with DBC files.

Source names
------------
Every DBC signal is offered as ``"Message.Signal"`` (e.g. ``"EEC1.EngSpeed"``).
When one message is logged on several buses the bare name would be
ambiguous, so it is then offered only with the bus as prefix,
``"can0:EEC1.EngSpeed"``; the prefixed form is accepted for any message.
Bus labels are the logged interface names (candump ``can0``) or ``can<N>``
with N counted from 0 as SocketCAN and python-can count: ASC/BLF channel 1,
TRC bus 1 and MF4 ``BusChannel`` 1 (CANedge ``CAN1``) are all ``can0``.

The mapping's ``[can]`` section::

    [can]
    dbc = ["../dbc/powertrain.dbc"]       # used when no --dbc is given (relative to the mapping's folder, or absolute)
    buses = { can0 = "pt", can1 = "body" } # rename buses; frames of unlisted buses are ignored
    j1939 = true                          # PGN matching for every extended-ID message
    j1939_source_address = 0x00           # or a list: keep J1939 frames from these senders only

    [can.isotp]
    pairs = [[0x7E4, 0x7EC]]              # ISO-TP request/response IDs to reassemble

Diagnostic responses (UDS 0x22, OBD2 modes 01/09) that span several frames
are reassembled (:mod:`hevval.ingest.isotp`) for the pairs the DBC marks, the
mapping declares, and the default 0x7E0..0x7E7 -> 0x7E8..0x7EF where the DBC
message at the response ID is longer than 8 bytes; the DBC message at the
response ID then describes the payload from the service byte on.

Values are in the DBC's units; the mapping converts them to SI
(``unit = "rpm"`` etc.).  Signals with a value table (gears, states) and
multiplexer signals are ``discrete``: they hold their value when resampled.
``RawLog.extra`` carries ``decode_errors`` (message -> failed frames),
``decode_error_reasons``, ``unknown_ids`` (ID -> frames with no DBC entry),
``units`` (source name -> DBC unit), ``messages`` (frames per message),
``isotp`` (per pair: counts and DIDs seen) and ``warnings`` (one line per
pair with broken responses).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hevval.core.errors import HevvalInputError
from hevval.ingest import candecode
from hevval.ingest.candecode import DbcSet, DecodeResult, Frames
from hevval.ingest.mapping import Mapping
from hevval.ingest.raw import RawLog
from hevval.core.run import Signal

from hevval.ingest.mapping import SPEC as _MAPPING_SPEC

CAN_KEYS = set(_MAPPING_SPEC["can"])  # one list of valid keys: the mapping's (checked when it is read)


@dataclass(frozen=True)
class CanOptions:
    """The mapping's ``[can]`` section, checked."""

    dbc: tuple[str, ...] = ()
    buses: dict | None = None  # logged bus label -> name used in source names
    j1939: bool = False
    source_addresses: tuple[int, ...] | None = None
    isotp_pairs: tuple[tuple[int, int], ...] = ()  # [can.isotp] pairs: (request ID, response ID)


def can_options(mapping: Mapping | None) -> CanOptions:
    if mapping is None or "can" not in mapping.sections:
        return CanOptions()
    sec = mapping.sections["can"]
    where = mapping.path

    def bad(what):
        return HevvalInputError(where, f"[can] {what}")

    if not isinstance(sec, dict):
        raise bad("must be a table")
    from hevval.core.schema import check_keys

    check_keys(where, {"can": sec}, {"can": _MAPPING_SPEC["can"]})  # a Mapping made in code, not read from a file
    dbc = sec.get("dbc", [])
    if isinstance(dbc, str):
        dbc = [dbc]
    if not isinstance(dbc, list) or not all(isinstance(d, str) for d in dbc):
        raise bad("dbc must be a file name or a list of them")
    if where:  # relative to the mapping's folder; ../dbc/ and absolute paths are fine (labs share DBCs)
        from hevval.core.schema import named_file

        dbc = tuple(str(named_file(where, d, "[can] dbc", "DBC file")) for d in dbc)
    buses = sec.get("buses")
    if buses is not None:
        if not isinstance(buses, dict) or not all(isinstance(v, str) and v for v in buses.values()):
            raise bad('buses must map logged bus labels to names, e.g. { can1 = "pt" }')
        if len(set(buses.values())) != len(buses):
            raise bad("buses: two logged buses get the same name")
    j1939 = sec.get("j1939", False)
    if not isinstance(j1939, bool):
        raise bad("j1939 must be true or false")
    sa = sec.get("j1939_source_address")
    if sa is not None:
        sa = [sa] if isinstance(sa, int) else sa
        if not isinstance(sa, list) or not all(isinstance(a, int) and 0 <= a <= 255 for a in sa):
            raise bad("j1939_source_address must be an address 0..255 or a list of them")
        sa = tuple(sa)
    return CanOptions(dbc=dbc, buses=buses, j1939=j1939, source_addresses=sa, isotp_pairs=_isotp_pairs(sec, bad))


def _isotp_pairs(sec: dict, bad) -> tuple[tuple[int, int], ...]:
    tp = sec.get("isotp", {})
    if not isinstance(tp, dict) or set(tp) - {"pairs"}:
        raise bad("isotp must be a table with the one key 'pairs', e.g. [can.isotp] pairs = [[0x7E4, 0x7EC]]")
    pairs = tp.get("pairs", [])
    ok = isinstance(pairs, list) and all(
        isinstance(p, list) and len(p) == 2 and all(isinstance(i, int) and 0 <= i < 1 << 29 for i in p)
        for p in pairs)
    if not ok:
        raise bad("isotp pairs must be a list of [request ID, response ID], e.g. [[0x7E4, 0x7EC]]")
    return tuple((int(a), int(b)) for a, b in pairs)


def dbc_paths(path, dbc, opts: CanOptions) -> list[str]:
    """The DBC files to use: ``--dbc`` (one or several) or the mapping's ``[can] dbc``."""
    if dbc is None or (isinstance(dbc, (list, tuple)) and not dbc):
        paths = list(opts.dbc)
    elif isinstance(dbc, (str, os.PathLike)):
        paths = [os.fspath(dbc)]
    else:
        paths = [os.fspath(d) for d in dbc]
    if not paths:
        raise HevvalInputError(path, "raw CAN frames need a DBC file to decode (give --dbc, "
                                     "or dbc = [...] in the mapping's [can] section)")
    return paths


def split_source(source: str) -> tuple[str | None, str, str]:
    """``"can1:EEC1.EngSpeed"`` -> ("can1", "EEC1", "EngSpeed"); the bus is optional."""
    bus, _, rest = source.rpartition(":")
    msg, dot, sig = rest.partition(".")
    if not dot or not msg or not sig:
        return None, "", ""
    return (bus or None), msg, sig


def check_mapping(mapping: Mapping | None, dbcs: DbcSet) -> set[tuple[str, str]] | None:
    """The (message, signal) pairs the mapping needs; every one must be in the DBC.
    None (decode everything) without a mapping or when it maps no channel."""
    if mapping is None or not mapping.channels:
        return None
    wanted = set()
    for c in mapping.channels:
        bus, msg, sig = split_source(c.source)
        if not msg:
            raise HevvalInputError(mapping.path, f"channel '{c.channel}': source '{c.source}' is not a "
                                                 "CAN signal name ('Message.Signal' or 'bus:Message.Signal')")
        msg = dbcs.canonical(msg)
        for name in dbcs.aliases.get(msg, [msg]):  # a name at several IDs: whichever occurs
            m = dbcs.message(name)
            if m is None:
                raise HevvalInputError(mapping.path, f"channel '{c.channel}': DBC {dbcs.label} has no message "
                                                     f"'{msg}' (for source '{c.source}')")
            names = [s.name for s in m.signals]
            why = getattr(dbcs, "dropped", {}).get((name, sig))
            if why:  # in the file, but no frame can carry it (hevval.ingest._dbcrepair)
                raise HevvalInputError(mapping.path, f"channel '{c.channel}': signal '{sig}' of message '{name}' "
                                                     f"in DBC {dbcs.label} cannot be decoded: {why}")
            if sig not in names:
                raise HevvalInputError(mapping.path, f"channel '{c.channel}': message '{name}' in DBC "
                                                     f"{dbcs.label} has no signal '{sig}' (it has: "
                                                     f"{', '.join(names[:12])})")
            wanted.add((name, sig))
    return wanted


def _one_of_aliases(path, where: str, msg: str, sig: str, dbcs: DbcSet, buses_of: dict) -> str:
    """The ``Name@0xID`` message meant by a plain ``Name`` defined at several IDs: the one
    that occurs in the log; several occurring is an error naming them."""
    names = dbcs.aliases[msg]
    seen = [n for n in names if n in buses_of]
    if len(seen) > 1:
        ids = ", ".join(n.partition("@")[2] for n in seen)
        raise HevvalInputError(path, f"{where}: message '{msg}' is defined at several IDs and {ids} all occur "
                                     f"in the log; name one in the mapping, e.g. '{seen[0]}.{sig}'")
    if not seen:
        ids = ", ".join(n.partition("@")[2] for n in names)
        raise HevvalInputError(path, f"{where}: no frame of message '{msg}' (IDs {ids}) in the log")
    return seen[0]


def rename_buses(frames: Frames, buses: dict | None) -> tuple[Frames, int]:
    """Apply the ``[can] buses`` table; frames on unlisted buses are removed (and counted)."""
    if not buses:
        return frames, 0
    keep_codes = [i for i, b in enumerate(frames.buses) if b in buses]
    keep = np.isin(frames.bus, keep_codes)
    new_labels = [buses[b] for b in frames.buses if b in buses]
    remap = np.full(max(len(frames.buses), 1), -1, dtype=np.int16)
    for new, old in enumerate(keep_codes):
        remap[old] = new
    dropped = int((~keep).sum())
    if dropped == 0 and len(keep_codes) == len(frames.buses):
        return Frames(frames.t, frames.id, frames.ext, remap[frames.bus], frames.length, frames.data,
                      new_labels), 0
    return Frames(frames.t[keep], frames.id[keep], frames.ext[keep], remap[frames.bus[keep]], frames.length[keep],
                  frames.data[keep], new_labels), dropped


def decode_log(path, frames: Frames, mapping: Mapping | None, dbc, info: dict | None = None,
               strict: bool = True) -> tuple[DecodeResult, DbcSet, dict]:
    """Decode frames of the log ``path``; returns (result, DBC set, facts for ``RawLog.extra``).

    Raises :class:`HevvalInputError` when no frame can be decoded (unless not ``strict``).  ``facts["warnings"]`` holds one line
    per ISO-TP pair with broken responses, stray or invalid frames, and ``facts["notices"]``
    one per message decoded with a remark (a payload longer than the DBC says), both only
    for the messages the mapping uses (all without one).
    """
    opts = can_options(mapping)
    dbcs = candecode.load_dbcs(dbc_paths(path, dbc, opts), j1939=opts.j1939)
    wanted = check_mapping(mapping, dbcs)
    if opts.buses:
        missing = [b for b in opts.buses if b not in frames.buses]
        if len(missing) == len(opts.buses):
            raise HevvalInputError(mapping.path, f"[can] buses: none of {', '.join(opts.buses)} is in {path} "
                                                 f"(it has: {', '.join(frames.buses) or 'no frames'})")
    frames, dropped = rename_buses(frames, opts.buses)
    if len(frames) == 0:
        raise HevvalInputError(path, "no CAN data frames in the log")
    from hevval.ingest import isotp

    pairs = isotp.pairs_for(dbcs, opts.isotp_pairs)
    result = candecode.decode(frames, dbcs, opts.source_addresses, wanted, isotp=pairs)
    if strict and not result.messages:
        common = sorted(result.unknown_ids.items(), key=lambda kv: -kv[1])[:5]
        ids = ", ".join(f"{k} ({v})" for k, v in common)
        extra = f"; {result.filtered} J1939 frames from other source addresses" if result.filtered else ""
        extra += "".join(f"; ISO-TP {p.label}: {_pair_summary(p)}" for p in result.isotp)
        raise HevvalInputError(path, f"no frame decodable with {dbcs.label}: none of {len(frames)} frames "
                                     f"has an ID in the DBC (most common: {ids}){extra}")
    if strict and all(r.decoded == 0 for r in result.messages.values()):
        reasons = "; ".join(f"{name}: {', '.join(f'{k} x{v}' for k, v in why.items())}"
                            for name, why in list(result.decode_error_reasons.items())[:3])
        raise HevvalInputError(path, f"no frame decodable with {dbcs.label}: every matching frame failed "
                                     f"to decode ({reasons})")
    facts = {
        "dbc": [str(p) for p in dbcs.paths],
        "buses": list(frames.buses),
        "frames": len(frames),
        "decode_errors": result.decode_errors,
        "decode_error_reasons": result.decode_error_reasons,
        "unknown_ids": result.unknown_ids,
        "messages": {f"{bus}:{name}": r.frames for (bus, name), r in result.messages.items()},
    }
    if result.filtered:
        facts["filtered_source_address"] = result.filtered
    if result.transport:
        facts["j1939_transport"] = result.transport
    used = None if wanted is None else {name for name, _ in wanted}
    if result.isotp:
        facts["isotp"] = {p.label: {**p.counts, "broken": p.broken, "dids": p.dids} for p in result.isotp}

        def mapped(p) -> bool:  # a pair whose response carries a mapped message
            m = candecode._resolve(dbcs, p.response, p.ext)
            return used is None or (m is not None and m.name in used)

        warn = [f"ISO-TP {p.label}: {_pair_summary(p)}" for p in result.isotp
                if mapped(p) and (p.broken or p.counts["stray_cf"] or p.counts["invalid"])]
        if warn:
            facts["warnings"] = warn
    notes = [f"{name} on {bus}: {k} {why}" for (bus, name), r in result.messages.items()
             if used is None or name in used for why, k in r.notices.items()]
    if notes:
        facts["notices"] = notes
    if dropped:
        facts["ignored_bus_frames"] = dropped
    for k, v in (info or {}).items():
        if v:
            facts[k] = v
    return result, dbcs, facts


def _pair_summary(p) -> str:
    """``74 responses, 2 broken (seq_gap 2), 3 stray_cf, 10 flow_control`` (counts that are not 0)."""
    from hevval.ingest.isotp import BROKEN

    broken = ", ".join(f"{k} {p.counts[k]}" for k in BROKEN if p.counts[k])
    out = [f"{p.responses} responses", f"{p.broken} broken" + (f" ({broken})" if broken else "")]
    out += [f"{p.counts[k]} {k}" for k in ("stray_cf", "flow_control", "invalid") if p.counts[k]]
    return ", ".join(out)


def signals_from_result(path, result: DecodeResult, mapping: Mapping | None, dbcs: DbcSet
                        ) -> tuple[dict[str, Signal], dict[str, str]]:
    """Source-named signals (see module doc) and their DBC units; checks the mapped ones."""
    buses_of: dict[str, list[str]] = {}
    for bus, name in result.messages:
        buses_of.setdefault(name, []).append(bus)
    signals: dict[str, Signal] = {}
    units: dict[str, str] = {}
    for (bus, name), r in result.messages.items():
        prefix = f"{bus}:" if len(buses_of[name]) > 1 else ""
        for sname, s in r.signals.items():
            if s.t.size == 0:
                continue
            key = f"{prefix}{name}.{sname}"
            signals[key] = Signal(s.t, s.v, "discrete" if s.discrete else None)
            units[key] = s.unit
    if mapping is None:
        return signals, units
    for c in mapping.channels:
        bus, msg, sig = split_source(c.source)
        where = f"channel '{c.channel}': source '{c.source}'"
        msg = dbcs.canonical(msg)
        if msg in dbcs.aliases:
            msg = _one_of_aliases(path, where, msg, sig, dbcs, buses_of)
        if bus is not None:
            r = result.messages.get((bus, msg))
            if r is None:
                seen = buses_of.get(msg)
                raise HevvalInputError(path, f"{where}: message '{msg}' not logged on bus '{bus}'"
                                             + (f" (seen on {', '.join(seen)})" if seen else " (not in the log)"))
            s = r.signals[sig]
            signals[c.source] = Signal(s.t, s.v, "discrete" if s.discrete else None)
            units[c.source] = s.unit
            results = [r]
        else:
            seen = buses_of.get(msg)
            if not seen:
                m = dbcs.message(msg)
                how = (f"PGN 0x{candecode.j1939_pgn(m.frame_id):04X}" if dbcs.is_j1939(m)
                       else f"ID {candecode.id_label(m.frame_id, m.is_extended_frame)}")
                pairs = [p for p in result.isotp if candecode._resolve(dbcs, p.response, p.ext) is m]
                tp = "".join(f"; ISO-TP {p.label}: {_pair_summary(p)}" for p in pairs)
                raise HevvalInputError(path, f"{where}: no frame of message '{msg}' ({how}) in the log"
                                             + (f" decoded{tp}" if tp else ""))
            if len(seen) > 1:
                raise HevvalInputError(path, f"{where}: message '{msg}' is logged on buses {', '.join(seen)}; "
                                             f"name one, e.g. '{seen[0]}:{msg}.{sig}'")
            results = [result.messages[(seen[0], msg)]]
            s = results[0].signals[sig]
            signals[c.source] = Signal(s.t, s.v, "discrete" if s.discrete else None)
            units[c.source] = s.unit
        r = results[0]
        if r.decoded == 0:
            why = ", ".join(f"{k} x{v}" for k, v in r.errors.items())
            p = pair_of(result, dbcs, r.bus, r.name)
            raise HevvalInputError(path, f"{where}: all {r.frames} frames of message '{msg}' failed to decode ({why})"
                                         + (f"; ISO-TP {p.label}: {_pair_summary(p)}" if p is not None else ""))
        n = r.signals[sig].t.size
        if n < 2:
            raise HevvalInputError(path, f"{where}: signal '{msg}.{sig}' has {n} decoded sample(s): "
                                         + what_happened(result, dbcs, r, sig))
    return signals, units


def _mux_values(msg, sig: str) -> str:
    """``Service = 98, DID = 257``: the multiplexer values a signal needs, outermost first."""
    by = {s.name: s for s in msg.signals}
    chain, s = [], by.get(sig)
    while s is not None and s.multiplexer_signal is not None and s.multiplexer_ids:
        ids = sorted(s.multiplexer_ids)
        chain.append(f"{s.multiplexer_signal} = {', '.join(map(str, ids[:4]))}{' ...' if len(ids) > 4 else ''}")
        s = by.get(s.multiplexer_signal)
    return ", ".join(reversed(chain))


def pair_of(result: DecodeResult, dbcs: DbcSet, bus: str, name: str):
    """The ISO-TP pair whose reassembled responses carry message ``name`` on ``bus``, or None."""
    for p in result.isotp:
        m = candecode._resolve(dbcs, p.response, p.ext)
        if p.bus == bus and m is not None and m.name == name:
            return p
    return None


def what_happened(result: DecodeResult, dbcs: DbcSet, r, sig: str | None = None) -> str:
    """What became of the frames of one message (and of one of its signals): for a "no samples"
    error.  ISO-TP responses reassembled and broken, frames decoded and failed (by reason),
    frames with the signal's multiplexer values, those too short for it, payloads longer than
    the DBC says."""
    parts = []
    p = pair_of(result, dbcs, r.bus, r.name)
    if p is not None:
        parts.append(f"ISO-TP {p.label}: {_pair_summary(p)}")
    fails = "; ".join(f"{k} x{v}" for k, v in r.errors.items())
    parts.append(f"{r.frames} frame(s) of message '{r.name}', {r.decoded} decoded"
                 + (f", {r.n_errors} failed ({fails})" if r.n_errors else ""))
    msg = dbcs.message(r.name)
    if sig is not None and sig in r.presence and msg is not None:
        with_mux, short, lengths = r.presence[sig]
        mux = _mux_values(msg, sig)
        if mux:
            parts.append(f"{with_mux} had {mux}")
        if short:
            s = next(x for x in msg.signals if x.name == sig)
            parts.append(f"{short} of those too short for '{sig}' ({', '.join(map(str, lengths))} bytes; it needs "
                         f"{candecode._span(s)[1] + 1}, the DBC declares {msg.length})")
        elif mux and with_mux == 0 and p is not None and p.dids:
            parts.append(f"the responses were {', '.join(f'{k} x{v}' for k, v in p.dids.items())}")
    parts += [f"{k} {why}" for why, k in r.notices.items()]
    return "; ".join(parts)


def rawlog_from_frames(path, frames: Frames, mapping: Mapping | None, dbc, fmt: str,
                       info: dict | None = None, start_time: float | None = None) -> RawLog:
    """Decode ``frames`` into a :class:`RawLog` (shared by the CAN-log and MF4 readers).

    Frame times that look like POSIX time (after 1973) are moved to an origin
    at the first frame, which becomes ``start_time``.
    """
    if len(frames) and start_time is None and frames.t[0] > 1e8:
        t0 = float(frames.t[0])
        frames = Frames(frames.t - t0, frames.id, frames.ext, frames.bus, frames.length, frames.data, frames.buses)
        start_time = t0
    result, dbcs, facts = decode_log(path, frames, mapping, dbc, info)
    signals, units = signals_from_result(path, result, mapping, dbcs)
    if not signals and getattr(dbcs, "dropped", None):
        # say why rather than "no channels": every signal the log carried was left out of the DBC
        why = "; ".join(f"{m}.{s}: {r}" for (m, s), r in list(dbcs.dropped.items())[:5])
        raise HevvalInputError(path, f"no signal could be decoded: the DBC's signals cannot be read ({why})")
    facts["units"] = units
    return RawLog(signals=signals, start_time=start_time, format=fmt, extra=facts)


def read_raw(path: str | os.PathLike, mapping: Mapping | None = None, dbc=None, suffix: str | None = None,
             **_) -> RawLog:
    """Decode a raw CAN log with ``dbc`` (a path or a list of paths); ``suffix``
    gives the format when ``path`` has none (an inflated ``.log.gz``).

    See the module documentation for source names and the ``[can]`` section.
    """
    from hevval.ingest._canlog import read_frames

    suffix = (suffix or Path(path).suffix).lower()
    frames, info = read_frames(path, suffix)
    fmt = {".log": "candump", ".asc": "asc", ".blf": "blf", ".trc": "trc"}.get(suffix, "can")
    return rawlog_from_frames(path, frames, mapping, dbc, fmt, info)
