"""Vectorised DBC decoding of raw CAN frames.

The readers (:mod:`hevval.ingest.can`, :mod:`hevval.ingest.mdf`) turn a log
into :class:`Frames`: flat numpy arrays, one row per frame.  :func:`decode`
then works per DBC *message*, never per frame: it groups all frames of one
identifier with one sort, and extracts each signal from the byte matrix of
those frames with a handful of whole-array integer operations.

Conventions
-----------
* Times are seconds from the log's origin (whatever the reader chose).
* Bit numbering is cantools': for a little-endian (Intel) signal ``start`` is
  its least significant bit, counted ``byte * 8 + bit`` with bit 0 the LSB of
  the byte; for a big-endian (Motorola) signal ``start`` is its *most*
  significant bit in the same numbering.
* Decoded values are ``raw * scale + offset`` exactly as cantools computes
  them with ``decode_choices=False``: value-table signals give their numeric
  raw value (gear numbers, state codes), never the label.
* A frame is decoded exactly when ``cantools.Message.decode`` would decode it:
  it must carry at least the DBC length of bytes (longer frames are fine) and
  every multiplexer it uses must hold a value the DBC knows.  Frames that fail
  are counted per message and reason, never silently dropped.
* J1939 messages (cantools ``protocol == "j1939"``, or all extended messages
  when asked) match by parameter group number, whatever the priority and
  source address; PDU1 groups ignore the destination address.  An optional
  source-address filter keeps only the listed senders.  Broadcast multi-packet
  messages (TP.CM BAM + TP.DT) are reassembled into virtual frames first.
* ISO-TP diagnostic responses (UDS, OBD2) of the given response IDs are
  reassembled into virtual frames at the response ID, one per response,
  stamped at its first frame (:mod:`hevval.ingest.isotp`), and decoded with
  the DBC message there from the service byte on; a payload shorter than the
  message gives the signals that fit.
* A message name defined at several IDs is named ``Name@0xID`` per message.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from hevval.core.errors import HevvalInputError

# J1939 transport protocol groups (SAE J1939-21)
PGN_TP_CM = 0xEC00  # connection management (BAM announces here)
PGN_TP_DT = 0xEB00  # data transfer packets
TP_BAM = 32  # TP.CM control byte of a broadcast announce message


# ----------------------------------------------------------------------------- frames
@dataclass
class Frames:
    """Raw CAN frames of one log, as arrays (one row per frame, time order).

    Attributes
    ----------
    t : float64 (n,)
        Reception time [s] from the log's origin.
    id : uint32 (n,)
        Arbitration identifier (11 or 29 bits, no flag bits).
    ext : bool (n,)
        True for 29-bit (extended) identifiers.
    bus : int16 (n,)
        Index into :attr:`buses` of the bus the frame was logged on.
    length : uint16 (n,)
        Number of data bytes the frame carried (0..64 for CAN FD).
    data : uint8 (n, w)
        Payload, zero padded to the widest frame of the log.
    buses : list of str
        Bus labels, e.g. ``"can1"`` (see :mod:`hevval.ingest.can` for naming).
    """

    t: np.ndarray
    id: np.ndarray
    ext: np.ndarray
    bus: np.ndarray
    length: np.ndarray
    data: np.ndarray
    buses: list[str] = field(default_factory=lambda: ["can0"])

    def __post_init__(self):
        self.t = np.asarray(self.t, dtype=np.float64)
        self.id = np.asarray(self.id, dtype=np.uint32)
        self.ext = np.asarray(self.ext, dtype=bool)
        self.bus = np.asarray(self.bus, dtype=np.int16)
        self.length = np.asarray(self.length, dtype=np.uint16)
        data = np.asarray(self.data, dtype=np.uint8)
        if data.ndim != 2:
            data = data.reshape(len(self.t), -1)
        self.data = data
        n = self.t.size
        for name in ("id", "ext", "bus", "length"):
            if getattr(self, name).shape != (n,):
                raise ValueError(f"Frames.{name} has shape {getattr(self, name).shape}, expected ({n},)")
        if self.data.shape[0] != n:
            raise ValueError(f"Frames.data has {self.data.shape[0]} rows, expected {n}")

    def __len__(self) -> int:
        return int(self.t.size)

    def sorted(self) -> "Frames":
        """The frames in time order (stable: equal times keep log order)."""
        if self.t.size < 2 or np.all(np.diff(self.t) >= 0):
            return self
        o = np.argsort(self.t, kind="stable")
        return Frames(self.t[o], self.id[o], self.ext[o], self.bus[o], self.length[o], self.data[o], list(self.buses))

    @staticmethod
    def concat(parts: Sequence["Frames"]) -> "Frames":
        """One frame set from several (bus labels merged by name), in time order."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return Frames(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((0, 8)), [])
        buses: list[str] = []
        for p in parts:
            buses += [b for b in p.buses if b not in buses]
        w = max(p.data.shape[1] for p in parts)
        data = np.zeros((sum(len(p) for p in parts), w), dtype=np.uint8)
        row, bus = 0, []
        for p in parts:
            data[row:row + len(p), :p.data.shape[1]] = p.data
            row += len(p)
            remap = np.array([buses.index(b) for b in p.buses] or [0], dtype=np.int16)
            bus.append(remap[p.bus])
        cat = np.concatenate
        return Frames(cat([p.t for p in parts]), cat([p.id for p in parts]), cat([p.ext for p in parts]),
                      cat(bus), cat([p.length for p in parts]), data, buses).sorted()


def id_label(frame_id: int, ext: bool) -> str:
    """``0x7E8`` for an 11-bit identifier, ``0x18FEF100`` for a 29-bit one."""
    return f"0x{frame_id:08X}" if ext else f"0x{frame_id:03X}"


def j1939_pgn(frame_id):
    """Parameter group number of 29-bit identifier(s): PDU1 groups (PF < 240)
    drop the destination address byte.  Works on ints and integer arrays."""
    pgn = (frame_id >> 8) & 0x3FFFF
    pf = (pgn >> 8) & 0xFF
    if isinstance(pgn, np.ndarray):
        return np.where(pf < 240, pgn & 0x3FF00, pgn)
    return pgn & 0x3FF00 if pf < 240 else pgn


# ----------------------------------------------------------------------------- DBCs
@dataclass
class DbcSet:
    """One or more DBC files, indexed for frame matching."""

    paths: list[str]
    messages: list  # cantools Message objects
    by_id: dict  # (frame_id, is_extended) -> Message (non-J1939 messages)
    by_pgn: dict  # pgn -> [Message, ...] (J1939 messages)
    origin: dict  # message name -> DBC path
    #: a name defined at several IDs -> the names its messages carry here, ``Name@0xID``
    aliases: dict = field(default_factory=dict)
    #: repairs made to load the files (:mod:`hevval.ingest._dbcrepair`), one line each
    notes: list = field(default_factory=list)
    #: (message, signal) -> why it cannot be decoded; such signals are not in the messages
    dropped: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        return ", ".join(Path(p).name for p in self.paths)

    def canonical(self, name: str) -> str:
        """``Name@0x7e8`` spelled as :meth:`load_dbcs` names it (``Name@0x7E8``); others unchanged."""
        base, at, ident = name.partition("@")
        if not at:
            return name
        try:
            fid = int(ident, 16)
        except ValueError:
            return name
        return f"{base}@{id_label(fid, fid > 0x7FF)}"

    def message(self, name: str):
        name = self.canonical(name)
        return next((m for m in self.messages if m.name == name), None)

    def is_j1939(self, msg) -> bool:
        return any(msg in ms for ms in self.by_pgn.values())


class _quiet:
    """Raise a logger's level to ERROR inside a ``with`` block."""

    def __init__(self, name: str):
        import logging

        self.log = logging.getLogger(name)

    def __enter__(self):
        self.level = self.log.level
        self.log.setLevel(40)

    def __exit__(self, *exc):
        self.log.setLevel(self.level)


def load_dbcs(paths: str | os.PathLike | Iterable[str | os.PathLike], j1939: bool = False) -> DbcSet:
    """Load DBC file(s).

    Parameters
    ----------
    paths : path or iterable of paths
        DBC files; messages of all are merged.  The same frame identifier in
        two files is an error.  A message name defined at several IDs (vendor
        files do this for one module on two ID ranges) is accepted: each of
        its messages is named ``Name@0xID`` and :attr:`DbcSet.aliases` lists
        them under the plain name.
    j1939 : bool
        Treat every extended-ID message as J1939 (PGN matching) even when the
        DBC marks none (by ``VFrameFormat "J1939PG"`` per message or the
        database attribute ``ProtocolType "J1939"``).

    A file cantools refuses for a known slip is loaded repaired, and signals
    no frame can carry are dropped (:mod:`hevval.ingest._dbcrepair`): both
    are listed in :attr:`DbcSet.notes` and :attr:`DbcSet.dropped`.
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    paths = [str(p) for p in paths]
    if not paths:
        raise HevvalInputError(None, "no DBC file given")
    messages, by_id, by_pgn, origin = [], {}, {}, {}
    notes: list[str] = []
    dropped: dict[tuple[str, str], str] = {}
    for p in paths:
        from hevval.core.schema import data_file

        data_file(p, "DBC file")  # a regular file of bounded size
        db = _load_one(p, notes)
        # cantools marks messages J1939 by their VFrameFormat "J1939PG"; a database-wide
        # ProtocolType "J1939" (as Vector's J1939 DBCs carry) means the same for us
        attrs = getattr(getattr(db, "dbc", None), "attributes", None) or {}
        proto = attrs.get("ProtocolType")
        whole_j1939 = j1939 or (proto is not None and str(proto.value).upper() == "J1939")
        for m in db.messages:
            _drop_undecodable(m, dropped)
            key = (m.frame_id, bool(m.is_extended_frame))
            if m.is_extended_frame and (m.protocol == "j1939" or whole_j1939):
                by_pgn.setdefault(int(j1939_pgn(m.frame_id)), []).append(m)
            else:
                if key in by_id:
                    raise HevvalInputError(p, f"frame id {id_label(*key)} of '{m.name}' is also "
                                              f"defined as '{by_id[key].name}' in {origin[id(by_id[key])]}")
                by_id[key] = m
            origin[id(m)] = p
            messages.append(m)
    if not messages:
        raise HevvalInputError(paths[0], "DBC file defines no messages")
    aliases: dict[str, list[str]] = {}
    count: dict[str, int] = {}
    for m in messages:
        count[m.name] = count.get(m.name, 0) + 1
    by_obj, origin = origin, {}
    for m in messages:
        if count[m.name] > 1:
            new = f"{m.name}@{id_label(m.frame_id, m.is_extended_frame)}"
            aliases.setdefault(m.name, []).append(new)
            m.name = new
        origin[m.name] = by_obj[id(m)]
    dropped = {(m.name, n): why for (m, n), why in dropped.items()}  # names as renamed above
    return DbcSet(paths, messages, by_id, by_pgn, origin, aliases, notes, dropped)


def _load_one(path: str, notes: list[str]):
    """cantools database of one DBC file; a file cantools refuses for a slip
    :func:`hevval.ingest._dbcrepair.repair_text` fixes is loaded repaired (the
    fixes appended to ``notes``), anything else is bad input with cantools' reason."""
    import cantools

    from hevval.ingest._dbcrepair import repair_text

    try:
        # cantools logs a warning for a name at two IDs: accepted here (see load_dbcs), not worth a line
        with _quiet("cantools"):
            return cantools.database.load_file(path, database_format="dbc", strict=False)
    except Exception as e:  # cantools raises parse errors of several libraries
        first = e
    try:
        with open(path, encoding="cp1252", errors="replace") as f:  # cantools' default DBC encoding
            text, fixed = repair_text(f.read())
        if fixed:
            with _quiet("cantools"):
                db = cantools.database.load_string(text, database_format="dbc", strict=False)
            notes += [f"{Path(path).name}: {n}" for n in fixed]
            return db
    except Exception as e:
        first = e
    from hevval.core.errors import excerpt

    import re

    # line and column, but not the quoted line of the file (it may be any file: /etc/passwd)
    msg = re.sub(r':\s*"[^"]*>>!<<.*$', "", " ".join(str(first).split())).removeprefix('DBC: "') or type(first).__name__
    raise HevvalInputError(path, f"not a readable DBC file: {excerpt(msg, 80)}") from None


def _drop_undecodable(msg, dropped: dict) -> None:
    """Drop the signals of ``msg`` no frame can carry (:func:`hevval.ingest._dbcrepair.undecodable`),
    recording ``(message, signal name) -> reason`` in ``dropped``: the rest of the message still decodes."""
    from hevval.ingest._dbcrepair import drop, undecodable

    bad = undecodable(msg)
    if bad:
        drop(msg, bad)
        dropped.update({(msg, n): why for n, why in bad.items()})


# ----------------------------------------------------------------------------- results
@dataclass
class DecodedSignal:
    """One decoded signal on one bus: times [s], values (DBC unit), metadata."""

    t: np.ndarray
    v: np.ndarray
    unit: str
    discrete: bool  # has a value table (or is a multiplexer): states, gears


@dataclass
class MessageResult:
    """Decoding outcome of one DBC message on one bus."""

    name: str
    bus: str
    frames: int  # frames matched to this message
    t: np.ndarray  # times [s] of the frames that decoded
    errors: dict[str, int]  # reason -> frames that failed
    signals: dict[str, DecodedSignal]
    duplicates: int = 0  # samples dropped because a timestamp repeated (last one kept)
    #: what was decoded but is worth a word, reason -> frames (a payload longer than the DBC says)
    notices: dict[str, int] = field(default_factory=dict)
    #: per signal: (decoded frames whose multiplexers hold the signal's values, of those the
    #: frames too short to carry it, the lengths those short frames had): why a signal has no samples
    presence: dict[str, tuple[int, int, tuple[int, ...]]] = field(default_factory=dict)

    @property
    def decoded(self) -> int:
        return int(self.t.size)

    @property
    def n_errors(self) -> int:
        return int(sum(self.errors.values()))


@dataclass
class DecodeResult:
    messages: dict[tuple[str, str], MessageResult]  # (bus, message name) -> result
    unknown_ids: dict[str, int]  # id label -> frames with no DBC entry
    filtered: int = 0  # J1939 frames dropped by the source-address filter
    transport: dict = field(default_factory=dict)  # J1939 TP statistics
    n_frames: int = 0
    isotp: list = field(default_factory=list)  # isotp.PairStats per (bus, response ID)

    @property
    def decode_errors(self) -> dict[str, int]:
        """Message name -> frames that failed to decode (all buses)."""
        out: dict[str, int] = {}
        for (_, name), r in self.messages.items():
            if r.n_errors:
                out[name] = out.get(name, 0) + r.n_errors
        return out

    @property
    def decode_error_reasons(self) -> dict[str, dict[str, int]]:
        out: dict[str, dict[str, int]] = {}
        for (_, name), r in self.messages.items():
            for why, k in r.errors.items():
                d = out.setdefault(name, {})
                d[why] = d.get(why, 0) + k
        return out


# ----------------------------------------------------------------------------- bit extraction
def _mask(length: int) -> np.uint64:
    return np.uint64((1 << length) - 1)


class _Words:
    """64-bit windows of a message's byte matrix, cached by first byte.

    ``sub`` is zero padded by at least 8 bytes beyond the last byte any signal
    touches, so every window exists.
    """

    def __init__(self, sub: np.ndarray):
        self.sub = sub
        self._le: dict[int, np.ndarray] = {}
        self._be: dict[int, np.ndarray] = {}

    def le(self, c: int) -> np.ndarray:
        w = self._le.get(c)
        if w is None:
            w = self._le[c] = np.ascontiguousarray(self.sub[:, c:c + 8]).view("<u8")[:, 0]
        return w

    def be(self, c: int) -> np.ndarray:
        w = self._be.get(c)
        if w is None:
            w = self._be[c] = np.ascontiguousarray(self.sub[:, c:c + 8]).view(">u8")[:, 0].astype(np.uint64)
        return w

    def byte(self, c: int) -> np.ndarray:
        return self.sub[:, c].astype(np.uint64)


def _span(sig) -> tuple[int, int]:
    """(first byte, last byte) a signal occupies."""
    if sig.byte_order == "little_endian":
        return sig.start // 8, (sig.start + sig.length - 1) // 8
    msb = (sig.start // 8) * 8 + (7 - sig.start % 8)  # position counted from byte 0's MSB
    return msb // 8, (msb + sig.length - 1) // 8


def _raw(words: _Words, sig) -> np.ndarray:
    """Unsigned raw bits of ``sig`` for every row, as uint64."""
    length = sig.length
    mask = _mask(length)
    if sig.byte_order == "little_endian":
        c, shift = sig.start // 8, sig.start % 8
        w = words.le(c)
        if shift == 0:
            return w & mask if length < 64 else w.copy()
        else:
            raw = w >> np.uint64(shift)
            if shift + length > 64:  # the signal spills into a ninth byte
                raw |= words.byte(c + 8) << np.uint64(64 - shift)
        return raw & mask if length < 64 else raw
    msb = (sig.start // 8) * 8 + (7 - sig.start % 8)
    c = msb // 8
    end = msb + length - 1 - 8 * c  # last bit, counted from the window's MSB
    w = words.be(c)
    if end <= 63:
        raw = w >> np.uint64(63 - end) if end < 63 else w.copy()
    else:  # ninth byte: shift the window up and take the top bits of the next byte
        raw = (w << np.uint64(end - 63)) | (words.byte(c + 8) >> np.uint64(71 - end))
    return raw & mask if length < 64 else raw


def _physical(raw: np.ndarray, sig) -> np.ndarray:
    """``raw * scale + offset`` as float64, after sign extension or float reinterpretation.

    The arithmetic follows Python's, as cantools uses it: an integer ``scale``
    multiplies the raw integer exactly (and an integer ``offset`` adds
    exactly) before the one rounding to float; a float ``scale`` multiplies
    the raw value rounded to float.  So values agree bit for bit even for
    signals wider than float64's 53-bit mantissa.
    """
    length = sig.length
    scale, offset = sig.scale, sig.offset
    if sig.is_float:
        if length == 32:
            val = raw.astype(np.uint32).view(np.float32).astype(np.float64)
        elif length == 64:
            val = raw.view(np.float64)
        else:  # cantools only knows 32- and 64-bit floats; half floats would be float16
            val = raw.astype(np.uint16).view(np.float16).astype(np.float64)
        ival = None
    elif scale == 1 and offset == 0 and isinstance(scale, int) and isinstance(offset, int) and not sig.is_signed:
        return raw.astype(np.float64)  # raw counts: one exact-or-rounded conversion, as Python's float(int)
    elif isinstance(scale, int) and length + abs(scale).bit_length() + 1 < 63 and abs(offset) < 2**61:
        ival = raw.astype(np.int64)
        if sig.is_signed and length < 64:
            ival -= ((ival >> (length - 1)) & 1) << length  # two's complement sign extension
    elif isinstance(scale, int):
        # would overflow int64 (signals of 60+ bits with a scale): exact Python ints, rare
        ival = raw.astype(object)
        if sig.is_signed:
            ival = np.where(ival >> (length - 1), ival - (1 << length), ival)
    else:
        if sig.is_signed:
            if length == 64:
                val = raw.view(np.int64).astype(np.float64)
            else:
                si = raw.astype(np.int64)
                si -= ((si >> (length - 1)) & 1) << length
                val = si.astype(np.float64)
        else:
            val = raw.astype(np.float64)
        ival = None
    if ival is not None:  # integer scale
        if scale != 1:
            ival = ival * scale
        if isinstance(offset, int):
            return (ival + offset).astype(np.float64) if offset else ival.astype(np.float64)
        return ival.astype(np.float64) + offset
    if scale != 1:
        val = val * scale
    if offset != 0:
        val = val + offset
    return val


def _unit(sig) -> str:
    return sig.unit or ""


# ----------------------------------------------------------------------------- decoding
def _groups(frames: Frames):
    """Unique (id, ext) keys, and for each the indices of its frames (time order)."""
    key = frames.id.astype(np.int64) | (frames.ext.astype(np.int64) << 32)
    # one stable sort: frames of one key end up contiguous and still in time order
    order = np.argsort(key, kind="stable")
    sk = key[order]
    starts = np.flatnonzero(np.diff(sk)) + 1 if sk.size else np.zeros(0, dtype=np.int64)
    bounds = np.concatenate([[0], starts, [sk.size]]).astype(np.int64)
    uniq = sk[bounds[:-1]] if sk.size else sk
    return uniq, order, bounds


def _resolve(dbcs: DbcSet, frame_id: int, ext: bool):
    """The DBC message for an identifier, or None."""
    m = dbcs.by_id.get((frame_id, ext))
    if m is not None or not ext or not dbcs.by_pgn:
        return m
    cands = dbcs.by_pgn.get(int(j1939_pgn(frame_id)))
    if not cands:
        return None
    if len(cands) > 1:  # same PGN from several senders in the DBC: prefer the matching one
        sa = frame_id & 0xFF
        for c in cands:
            if c.frame_id & 0xFF == sa:
                return c
    return cands[0]


def decode(frames: Frames, dbcs: DbcSet, source_addresses: Iterable[int] | None = None,
           wanted: set[tuple[str, str]] | None = None, transport: bool = True,
           isotp: dict | None = None, truncated: bool = False) -> DecodeResult:
    """Decode all frames with the DBC set.

    Parameters
    ----------
    frames : Frames
        In time order (see :meth:`Frames.sorted`).
    dbcs : DbcSet
    source_addresses : iterable of int, optional
        J1939 only: keep frames from these source addresses (others are
        counted in :attr:`DecodeResult.filtered`).
    wanted : set of (message, signal), optional
        Decode only these signals (frame validity is still checked for all
        messages, so error counts do not depend on it).
    transport : bool
        Reassemble J1939 TP.BAM messages (when the DBC has J1939 messages).
    isotp : dict, optional
        ISO-TP response streams, ``(response ID, extended) -> (request ID or
        None, byte limit)`` (:func:`hevval.ingest.isotp.pairs_for`): their
        frames are reassembled into virtual frames at the response ID, one per
        response, stamped at its first frame, and decoded with the DBC message
        there (:mod:`hevval.ingest.isotp`).
    truncated : bool
        Frames may be shorter than their DBC message; signals beyond a frame's
        end are absent (used for the ISO-TP payloads).
    """
    frames = frames.sorted()
    sa_ok = None if source_addresses is None else np.array(sorted(set(int(a) for a in source_addresses)))
    uniq, order, bounds = _groups(frames)
    per_msg: dict[str, list[np.ndarray]] = {}
    msg_of: dict[str, object] = {}
    unknown: dict[str, int] = {}
    tp_idx: list[np.ndarray] = []
    diag: list[tuple[tuple[int, bool], np.ndarray]] = []
    filtered = 0
    j1939 = bool(dbcs.by_pgn)
    for k, key in enumerate(uniq.tolist()):
        fid, ext = key & 0xFFFFFFFF, bool(key >> 32)
        idx = order[bounds[k]:bounds[k + 1]]
        if isotp and (fid, ext) in isotp:
            diag.append(((fid, ext), idx))
            continue
        if j1939 and ext and transport and int(j1939_pgn(fid)) in (PGN_TP_CM, PGN_TP_DT):
            tp_idx.append(idx)
            continue
        m = _resolve(dbcs, fid, ext)
        if m is None:
            unknown[id_label(fid, ext)] = int(idx.size)
            continue
        if sa_ok is not None and dbcs.is_j1939(m) and (fid & 0xFF) not in sa_ok:
            filtered += int(idx.size)
            continue
        per_msg.setdefault(m.name, []).append(idx)
        msg_of[m.name] = m

    results: dict[tuple[str, str], MessageResult] = {}
    for name, parts in per_msg.items():
        idx = np.sort(np.concatenate(parts)) if len(parts) > 1 else parts[0]
        for r in _decode_message(frames, idx, msg_of[name], wanted, truncated):
            results[(r.bus, r.name)] = r

    tp_stats: dict = {}
    if tp_idx:
        idx = np.sort(np.concatenate(tp_idx))
        virtual, tp_stats = _reassemble_bam(frames, idx)
        if len(virtual):
            sub = decode(virtual, dbcs, source_addresses, wanted, transport=False)
            for key, r in sub.messages.items():
                results[key] = _merge(results[key], r) if key in results else r
            for lab, k in sub.unknown_ids.items():
                unknown[f"{lab} (TP)"] = k
            filtered += sub.filtered
    pair_stats = []
    if diag:
        virtual, pair_stats = _reassemble_isotp(frames, diag, isotp, dbcs)
        if len(virtual):
            sub = decode(virtual, dbcs, None, wanted, transport=False, truncated=True)
            results.update(sub.messages)
    return DecodeResult(messages=results, unknown_ids=unknown, filtered=filtered,
                        transport=tp_stats, n_frames=len(frames), isotp=pair_stats)


def _reassemble_isotp(frames: Frames, diag, pairs, dbcs: DbcSet) -> tuple[Frames, list]:
    """Virtual frames (one per complete response, at its first frame's time)
    and per-stream statistics, from the frames of the ISO-TP response IDs."""
    from hevval.ingest import isotp

    keys = [k for k, _ in diag]
    idx = np.concatenate([i for _, i in diag])
    code = np.concatenate([np.full(i.size, j, dtype=np.int64) for j, (_, i) in enumerate(diag)])
    o = np.argsort(idx, kind="stable")  # back to time order across IDs
    idx, code = idx[o], code[o]
    code = code * max(len(frames.buses), 1) + frames.bus[idx]  # one stream per (ID, bus)
    streams, stream = np.unique(code, return_inverse=True)
    nb = max(len(frames.buses), 1)
    maxlen = np.array([pairs[keys[c // nb]][1] for c in streams.tolist()], dtype=np.int64)
    resp = isotp.reassemble(stream, frames.data[idx], frames.length[idx], maxlen)
    vstream = stream[resp.first]
    # virtual frames only where a DBC message can decode them (else only counted)
    known = np.array([_resolve(dbcs, *keys[c // nb]) is not None for c in streams.tolist()], dtype=bool)
    sel = np.flatnonzero(known[vstream]) if vstream.size else np.zeros(0, np.int64)
    rows = idx[resp.first[sel]]
    virtual = Frames(frames.t[rows], frames.id[rows], frames.ext[rows], frames.bus[rows],
                     resp.length[sel], resp.matrix(sel), list(frames.buses))
    svc = isotp.service_codes(resp)
    stats = []
    for j, c in enumerate(streams.tolist()):
        (rid, ext), bus = keys[c // nb], frames.buses[c % nb] if frames.buses else "can0"
        u, k = np.unique(svc[vstream == j], return_counts=True)
        dids = {isotp.service_label(int(a)): int(b) for a, b in zip(u.tolist(), k.tolist())}
        stats.append(isotp.PairStats(bus, pairs[(rid, ext)][0], rid, ext,
                                     dict(zip(isotp.COUNTERS, resp.counts[j].tolist())), dict(sorted(dids.items()))))
    return virtual, stats


def _merge(a: MessageResult, b: MessageResult) -> MessageResult:
    """Union of two results for the same message and bus (single and multi-packet frames)."""
    errors = dict(a.errors)
    for k, v in b.errors.items():
        errors[k] = errors.get(k, 0) + v
    sigs = {}
    for n in set(a.signals) | set(b.signals):
        sa, sb = a.signals.get(n), b.signals.get(n)
        if sa is None or sb is None:
            sigs[n] = sa or sb
            continue
        t = np.concatenate([sa.t, sb.t])
        v = np.concatenate([sa.v, sb.v])
        o = np.argsort(t, kind="stable")
        t, v, _ = _dedup(t[o], v[o])
        sigs[n] = DecodedSignal(t, v, sa.unit, sa.discrete)
    notices = dict(a.notices)
    for k, v in b.notices.items():
        notices[k] = notices.get(k, 0) + v
    presence = dict(a.presence)
    for k, (m, sh, ln) in b.presence.items():
        m0, sh0, ln0 = presence.get(k, (0, 0, ()))
        presence[k] = (m0 + m, sh0 + sh, tuple(sorted(set(ln0) | set(ln))))
    return MessageResult(a.name, a.bus, a.frames + b.frames, np.sort(np.concatenate([a.t, b.t])), errors, sigs,
                         a.duplicates + b.duplicates, notices, presence)


def _dedup(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Keep the last sample of every run of equal timestamps (a log's clock
    resolution can give two frames one stamp; a signal needs increasing time)."""
    if t.size < 2:
        return t, v, 0
    keep = np.empty(t.size, dtype=bool)
    keep[-1] = True
    np.not_equal(t[1:], t[:-1], out=keep[:-1])
    if keep.all():
        return t, v, 0
    return t[keep], v[keep], int(t.size - keep.sum())


def _decode_message(frames: Frames, idx: np.ndarray, msg, wanted, truncated: bool = False) -> list[MessageResult]:
    """Decode the frames ``idx`` of one DBC message; one result per bus.

    ``truncated``: frames shorter than the DBC length are not errors; a signal
    is present only where it ends within the frame (cantools'
    ``allow_truncated=True``).  For reassembled ISO-TP payloads, whose length
    is exact and differs by DID while the DBC length is the longest.
    """
    need = int(msg.length)
    errors: dict[str, int] = {}
    lengths = frames.length[idx]
    short = lengths < need
    if truncated:
        short = np.zeros(idx.size, dtype=bool)
    if short.any():
        got = np.unique(lengths[short])
        errors[f"frame shorter than DBC length {need} (got {', '.join(map(str, got[:5].tolist()))})"] = int(short.sum())
        ok_idx = idx[~short]
    else:
        ok_idx = idx
    signals = list(msg.signals)
    top = max([_span(s)[1] for s in signals] + [need - 1, 0])
    width = top + 1 + 8  # 8 spare bytes: every 64-bit window exists
    m = ok_idx.size
    sub = np.zeros((m, width), dtype=np.uint8)
    w = min(width, frames.data.shape[1])
    if m:
        sub[:, :w] = frames.data[ok_idx, :w]
    words = _Words(sub)

    by_name = {s.name: s for s in signals}
    phys: dict[str, np.ndarray] = {}

    def value(s):
        v = phys.get(s.name)
        if v is None:
            v = phys[s.name] = _physical(_raw(words, s), s)
        return v

    # Multiplexing: a signal is present where its multiplexer (itself possibly
    # multiplexed) is present and holds one of its ids; a frame whose active
    # multiplexer holds an id the DBC does not list fails, as in cantools.
    active: dict[str, np.ndarray] = {}

    lengths_ok = frames.length[ok_idx]

    def fits(s) -> np.ndarray | bool:
        """The frames long enough to carry ``s`` (always, unless payloads may be short)."""
        return lengths_ok > _span(s)[1] if truncated else True

    def muxed(s) -> np.ndarray:
        """The frames whose multiplexers (each itself carried) hold the values ``s`` needs."""
        if s.multiplexer_signal is None or not s.multiplexer_ids:
            return np.ones(m, dtype=bool)
        mux = by_name[s.multiplexer_signal]
        muxval = value(mux).astype(np.int64)  # cantools compares int(scaled value)
        return present(mux) & np.isin(muxval, list(s.multiplexer_ids))

    def present(s) -> np.ndarray:
        a = active.get(s.name)
        if a is not None:
            return a
        a = active[s.name] = muxed(s) & fits(s)
        return a

    bad = np.zeros(m, dtype=bool)
    for s in signals:
        if s.is_multiplexer:
            ids = {i for c in signals if c.multiplexer_signal == s.name for i in (c.multiplexer_ids or ())}
            # a value the multiplexer's value table names is valid with no signals of its own (cantools)
            ids = sorted(ids | {int(k) for k in (s.choices or {})})
            if ids:
                bad |= present(s) & ~np.isin(value(s).astype(np.int64), ids)
    if bad.any():
        errors["multiplexer value not in DBC"] = int(bad.sum())
        good = ~bad
    else:
        good = None

    # a reassembled payload longer than the DBC message: its declared bytes are decoded (as
    # cantools does), and that is said once, counted; shorter ones carry only the signals that fit
    notices = {}
    longer = np.zeros(m, dtype=bool)
    if truncated and m:
        longer = (lengths_ok > need) & (True if good is None else good)
        if longer.any():
            got = np.unique(lengths_ok[longer])
            notices[f"payload(s) longer than the DBC's {need} bytes (got {', '.join(map(str, got[:5].tolist()))}): "
                    f"the declared {need} bytes decoded"] = int(longer.sum())
    t_all = frames.t[ok_idx]
    bus_all = frames.bus[ok_idx]
    t_ok = t_all if good is None else t_all[good]
    bus_ok = bus_all if good is None else bus_all[good]
    decoded = {}
    for s in signals:
        if wanted is not None and (msg.name, s.name) not in wanted:
            continue
        sel = present(s) if good is None else present(s) & good
        full = sel.all()
        v = value(s)
        decoded[s.name] = (None if full else sel, v if full else v[sel])

    codes = np.unique(bus_ok) if bus_ok.size else np.unique(frames.bus[idx])
    out = []
    for code in codes.tolist():
        bus = frames.buses[code]
        on_bus_all = frames.bus[idx] == code
        n_frames = int(on_bus_all.sum())
        if len(codes) > 1:
            # errors per bus: recount on this bus' frames only
            errs = {}
            sh = short & on_bus_all
            if sh.any():
                errs[next(k for k in errors if k.startswith("frame shorter"))] = int(sh.sum())
            if good is not None:
                b = (bad & (bus_all == code)).sum()
                if b:
                    errs["multiplexer value not in DBC"] = int(b)
            bus_sel_ok = bus_ok == code
        else:
            errs, bus_sel_ok = dict(errors), None
        sigs, dups, presence = {}, 0, {}
        on_bus = bus_all == code
        for sname in decoded:
            sig = by_name[sname]
            with_mux = muxed(sig) & on_bus & (True if good is None else good)
            short = with_mux & ~fits(sig) if truncated else np.zeros(m, dtype=bool)
            presence[sname] = (int(with_mux.sum()), int(short.sum()),
                               tuple(np.unique(lengths_ok[short])[:5].tolist()))
        n_long = {k: int(np.sum(on_bus & longer)) for k in notices} if len(codes) > 1 else notices
        for sname, (sel, v) in decoded.items():
            s = by_name[sname]
            if sel is None:
                ts = t_ok
            else:
                ts = t_all[sel]
            if bus_sel_ok is not None:
                bsel = (bus_all[sel] if sel is not None else bus_ok) == code
                ts, v = ts[bsel], v[bsel]
            ts, vs, d = _dedup(ts, v)
            dups = max(dups, d)
            sigs[sname] = DecodedSignal(ts, vs, _unit(s), bool(s.choices) or bool(s.is_multiplexer))
        t_bus = t_ok if bus_sel_ok is None else t_ok[bus_sel_ok]
        out.append(MessageResult(msg.name, bus, n_frames, t_bus, errs, sigs, dups,
                                 {k: v for k, v in n_long.items() if v}, presence))
    return out


# ----------------------------------------------------------------------------- J1939 TP.BAM
def _reassemble_bam(frames: Frames, idx: np.ndarray) -> tuple[Frames, dict]:
    """Virtual frames from J1939 broadcast multi-packet transfers.

    A BAM session is keyed by (bus, source address): TP.CM with control byte
    32 announces size, packet count and PGN; TP.DT packets carry sequence
    number + 7 bytes.  The virtual frame has the announced PGN (priority 6,
    destination 0xFF for PDU1 groups), the sender's source address, the
    announced number of bytes, and the time of its last packet.  This loop
    runs over transport frames only, which are a small part of any log.
    """
    ids = frames.id[idx]
    pgns = j1939_pgn(ids.astype(np.int64))
    data = frames.data[idx]
    stats = {"tp_frames": int(idx.size), "bam_complete": 0, "bam_incomplete": 0, "tp_other": 0}
    sessions: dict[tuple[int, int], dict] = {}
    out_t, out_id, out_bus, out_data = [], [], [], []

    def finish_incomplete(key):
        if key in sessions:
            stats["bam_incomplete"] += 1
            del sessions[key]

    for j in range(idx.size):
        i = idx[j]
        sa = int(ids[j] & 0xFF)
        key = (int(frames.bus[i]), sa)
        row = data[j]
        if pgns[j] == PGN_TP_CM:
            if frames.length[i] < 8 or row[0] != TP_BAM:
                stats["tp_other"] += 1  # RTS/CTS connection mode: peer-to-peer, not reassembled
                continue
            finish_incomplete(key)
            size = int(row[1]) | (int(row[2]) << 8)
            pgn = int(row[5]) | (int(row[6]) << 8) | (int(row[7]) << 16)
            sessions[key] = {"size": size, "packets": int(row[3]), "pgn": pgn, "next": 1,
                             "buf": bytearray()}
        else:
            s = sessions.get(key)
            if s is None:
                stats["tp_other"] += 1
                continue
            seq = int(row[0])
            if seq != s["next"]:
                finish_incomplete(key)  # lost or reordered packet: the message is unusable
                continue
            s["buf"] += bytes(row[1:8])
            s["next"] += 1
            if seq == s["packets"]:
                pgn = s["pgn"]
                da = 0xFF if ((pgn >> 8) & 0xFF) < 240 else 0
                out_t.append(frames.t[i])
                out_id.append((6 << 26) | ((pgn | da) << 8) | sa)
                out_bus.append(frames.bus[i])
                out_data.append(bytes(s["buf"][:s["size"]]))
                stats["bam_complete"] += 1
                del sessions[key]
    stats["bam_incomplete"] += len(sessions)
    n = len(out_t)
    width = max([len(d) for d in out_data] + [8])
    mat = np.zeros((n, width), dtype=np.uint8)
    for r, d in enumerate(out_data):
        mat[r, :len(d)] = np.frombuffer(d, dtype=np.uint8)
    virt = Frames(np.array(out_t, dtype=float), np.array(out_id, dtype=np.uint32), np.ones(n, dtype=bool),
                  np.array(out_bus, dtype=np.int16), np.array([len(d) for d in out_data], dtype=np.uint16),
                  mat, list(frames.buses))
    return virt, stats
