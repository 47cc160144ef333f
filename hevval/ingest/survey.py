"""What is in a log: per message and signal (raw CAN, MF4 bus logging) or per
channel (CSV, MCAP, Parquet, MF4 channels) the sample count, mean rate, the
longest gap and the timing jitter; for CAN also the IDs with no DBC entry and
the frames that failed to decode.

``inspect_log`` is the library call; ``hevval inspect`` only formats it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hevval.core.errors import HevvalInputError

CAN_SUFFIXES = {".log", ".asc", ".blf", ".trc"}
MDF_SUFFIXES = {".mf4", ".mdf"}


@dataclass(frozen=True)
class Timing:
    """Timing of one sample stream.

    count: samples; rate: mean rate [Hz] = (distinct stamps - 1) / span; max_gap:
    longest interval between samples [s]; jitter: standard deviation of the
    intervals [s] (0 for a perfectly periodic stream); repeated: samples whose
    stamp equals the one before (rate, gap and jitter are those of the distinct
    stamps: a repeat is not a sample at twice the rate).  NaN when undefined.
    """

    count: int
    rate: float
    max_gap: float
    jitter: float
    repeated: int = 0

    @classmethod
    def of(cls, t: np.ndarray) -> "Timing":
        t = np.asarray(t, dtype=float)
        n = int(t.size)
        if n >= 2:
            keep = np.r_[True, t[1:] != t[:-1]]
            t = t[keep]
        repeated = n - int(t.size)
        if t.size < 2:
            return cls(n, float("nan"), float("nan"), float("nan"), repeated)
        dt = np.diff(t)
        span = t[-1] - t[0]
        rate = (t.size - 1) / span if span > 0 else float("inf")
        return cls(n, float(rate), float(dt.max()), float(dt.std()), repeated)


@dataclass
class MessageReport:
    """One message on one bus.  ``timing.count`` is every frame matched to the
    message (decoded or not); its rate, gap and jitter are those of the frames
    that decoded (of all frames when no DBC is given)."""

    bus: str
    name: str  # DBC message name, or the frame ID when no DBC is given
    frame_id: str
    timing: Timing  # of the frames matched to the message
    decoded: int
    errors: dict[str, int]
    signals: dict[str, Timing] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    notices: dict[str, int] = field(default_factory=dict)  # decoded with a remark -> frames


@dataclass
class MappedChannel:
    """One channel of the mapping: where it comes from, its unit as found in the
    source ('' for none), the unit converted from and to (``by``: "mapping",
    "source" or "taken as SI"), and the timing of its logged samples."""

    channel: str
    source: str
    found: str
    used: str | None
    to: str | None
    by: str
    timing: Timing


@dataclass
class LogReport:
    """Result of :func:`inspect_log`."""

    path: str
    format: str
    frames: int | None = None  # raw CAN frames in the log (None: not a frame log)
    buses: list[str] = field(default_factory=list)
    messages: list[MessageReport] = field(default_factory=list)
    unknown_ids: dict[str, int] = field(default_factory=dict)
    channels: dict[str, Timing] = field(default_factory=dict)  # non-CAN logs
    units: dict[str, str] = field(default_factory=dict)
    notes: dict = field(default_factory=dict)  # transport, filtered, skipped frame types
    mapped: list[MappedChannel] = field(default_factory=list)  # with --mapping
    isotp: list = field(default_factory=list)  # hevval.ingest.isotp.PairStats per pair and bus
    #: counted problems decoding went on over (broken ISO-TP responses of a pair the mapping
    #: uses), the same lines ``validate`` and ``ingest`` print as warnings
    warnings: list[str] = field(default_factory=list)

    @property
    def decode_errors(self) -> dict[str, int]:
        return {m.name: sum(m.errors.values()) for m in self.messages if m.errors}


def _frames_of(path: Path):
    if path.suffix.lower() in CAN_SUFFIXES:
        from hevval.ingest._canlog import read_frames

        return read_frames(path)
    from hevval.ingest import mdf

    return mdf.read_frames(path)


def _frame_report(path: Path, fmt: str, frames, info: dict) -> LogReport:
    """Per-ID timing of raw frames, when no DBC is given."""
    rep = LogReport(str(path), fmt, frames=len(frames), buses=list(frames.buses), notes=dict(info))
    from hevval.ingest.candecode import id_label

    key = frames.id.astype(np.int64) | (frames.ext.astype(np.int64) << 32) | (frames.bus.astype(np.int64) << 33)
    uniq, inv = np.unique(key, return_inverse=True)
    order = np.argsort(inv, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(np.bincount(inv, minlength=uniq.size))])
    for k, kk in enumerate(uniq.tolist()):
        idx = order[bounds[k]:bounds[k + 1]]
        lab = id_label(kk & 0xFFFFFFFF, bool((kk >> 32) & 1))
        rep.messages.append(MessageReport(frames.buses[kk >> 33], lab, lab, Timing.of(frames.t[idx]),
                                          decoded=0, errors={}))
    return rep


def _inspect_gzipped(path: Path, dbc, mapping) -> LogReport:
    """A gzip-compressed frame log: the same report as for the plain file, under its own name."""
    import gzip
    import shutil
    import tempfile
    import zlib

    with tempfile.TemporaryDirectory(prefix="hevval-") as d:
        inner = Path(d) / path.stem
        try:
            with gzip.open(path, "rb") as src, open(inner, "wb") as dst:
                shutil.copyfileobj(src, dst, 1 << 20)
        except (OSError, EOFError, zlib.error) as e:
            raise HevvalInputError(path, f"not a readable gzip file: {e}") from None
        try:
            rep = inspect_log(inner, dbc=dbc, mapping=mapping)
        except HevvalInputError as e:
            raise HevvalInputError(path if e.path == str(inner) else e.path, e.what) from None
    rep.path = str(path)
    return rep


def inspect_log(path: str | os.PathLike, dbc=None, mapping=None) -> LogReport:
    """Inspect a log.

    Parameters
    ----------
    path : path
        Any log hevval reads.
    dbc : path or list of paths, optional
        DBC file(s) for raw CAN frames (candump/ASC/BLF/TRC, MF4 bus logging);
        without one, frames are reported per identifier.
    mapping : path or Mapping, optional
        Its ``[can]`` section (buses, J1939 source-address filter, DBC list)
        applies; for other formats its ``[time]`` section.
    """
    from hevval.ingest import _module, READERS  # noqa: F401  (suffix check, same message as read)
    from hevval.ingest import mapping as _mapping

    path = Path(path)
    _module(READERS, path, "inspect")
    if not path.is_file():
        raise HevvalInputError(path, "no such file")
    if path.stat().st_size == 0:
        raise HevvalInputError(path, "empty file")
    if path.suffix.lower() == ".gz" and Path(path.stem).suffix.lower() in CAN_SUFFIXES | MDF_SUFFIXES:
        return _inspect_gzipped(path, dbc, mapping)
    if isinstance(mapping, (str, os.PathLike)):
        mapping = _mapping.load(mapping)
    suffix = path.suffix.lower()
    fmt = suffix[1:]
    got = None
    if suffix in CAN_SUFFIXES or suffix in MDF_SUFFIXES:
        got = _frames_of(path)
    if got is not None:
        frames, info = got
        from hevval.ingest import can, candecode

        opts = can.can_options(mapping)
        if dbc is None and not opts.dbc:
            return _frame_report(path, fmt, frames, info)
        # inspect everything in the log, not just what the mapping's channels need
        scan = None if mapping is None else _mapping.Mapping(path=mapping.path, sections=mapping.sections)
        result, dbcs, facts = can.decode_log(path, frames, scan, dbc, info)
        rep = LogReport(str(path), fmt, frames=facts["frames"], buses=facts["buses"],
                        unknown_ids=dict(sorted(result.unknown_ids.items(), key=lambda kv: -kv[1])))
        for k in ("j1939_transport", "filtered_source_address", "ignored_bus_frames",
                  "remote_frames", "error_frames", "fd_frames"):
            if k in facts:
                rep.notes[k] = facts[k]
        if dbcs.notes:  # repairs made to load a DBC (hevval.ingest._dbcrepair)
            rep.notes["dbc_repairs"] = "; ".join(dbcs.notes)
        if dbcs.dropped:
            rep.notes["undecodable_signals"] = "; ".join(f"{m}.{s} ({why})" for (m, s), why in dbcs.dropped.items())
        from hevval.ingest.candecode import id_label, j1939_pgn

        # frames matched per message: decoded plus failed, with times from the decoded ones
        for (bus, name), r in sorted(result.messages.items()):
            m = dbcs.message(name)
            fid = (f"PGN 0x{j1939_pgn(m.frame_id):04X}" if dbcs.is_j1939(m)
                   else id_label(m.frame_id, m.is_extended_frame))
            mr = MessageReport(bus, name, fid, Timing.of(r.t), decoded=r.decoded, errors=dict(r.errors),
                               notices=dict(r.notices))
            mr.timing = Timing(r.frames, mr.timing.rate, mr.timing.max_gap, mr.timing.jitter)
            for sname, s in r.signals.items():
                mr.signals[sname] = Timing.of(s.t)
                mr.units[sname] = s.unit
            rep.messages.append(mr)
        rep.isotp = list(result.isotp)
        used = None
        if mapping is not None and mapping.channels:
            used = {name for name, _ in can.check_mapping(mapping, dbcs)}
        # warnings and notices as validate prints them: for the messages the mapping uses
        rep.warnings = [f"ISO-TP {p.label}: {can._pair_summary(p)}" for p in result.isotp
                        if (p.broken or p.counts["stray_cf"] or p.counts["invalid"])
                        and (used is None or getattr(candecode._resolve(dbcs, p.response, p.ext), "name", None) in used)]
        notes = [f"{m.name} on {m.bus}: {k} {why}" for m in rep.messages if used is None or m.name in used
                 for why, k in m.notices.items()]
        if notes:
            rep.notes["decoding"] = "; ".join(notes)
        if mapping is not None and mapping.channels:
            signals, units = can.signals_from_result(path, result, mapping, dbcs)
            rep.mapped = _mapped(mapping, signals, units, path)
        return rep
    from hevval.ingest import read_raw

    raw, _ = read_raw(path, mapping, dbc, duplicates="keep")  # repeated stamps are counted, not refused
    rep = LogReport(str(path), raw.format or fmt, units=dict(raw.extra.get("units", {})))
    reps = raw.extra.get("time_repeats")
    if reps:
        policy = mapping.time_duplicates if mapping is not None else "error"
        rep.notes["repeated_stamps"] = (f"time column '{reps['column']}' repeats {reps['rows']} stamp(s); "
                                        + ("reading it stops there: set [time] duplicates = \"first\", \"last\" "
                                           "or \"mean\"" if policy == "error" else f"[time] duplicates = {policy!r}"))
    for name, s in sorted(raw.signals.items()):
        rep.channels[name] = Timing.of(s.t)
    if mapping is not None and mapping.channels:
        rep.mapped = _mapped(mapping, raw.signals, rep.units, path)
    return rep


def _mapped(mapping, signals: dict, units: dict, path) -> list[MappedChannel]:
    """The mapping's channels as :class:`MappedChannel` rows (unit errors are exit 2, as for ingest)."""
    from hevval.ingest.mapping import unit_use

    out = []
    for c in mapping.channels:
        s = signals.get(c.source)
        if s is None:
            raise HevvalInputError(mapping.path, f"channel '{c.channel}': source signal '{c.source}' not in {path}")
        u = unit_use(c, units.get(c.source), mapping.path)
        out.append(MappedChannel(c.channel, c.source, u.found, u.used, u.to, u.by, Timing.of(s.t)))
    return out
