"""Low-level MCAP record scanning, independent of the mcap library's reader.

Why not ``mcap.reader``: it builds one Python object per record and decodes
one message at a time, which dominates the time to read a bench log.  Here a
file is read whole and chunks are decompressed in one call each.  When a
chunk is followed by its MessageIndex records (the usual writer setting) its
messages are located from those indexes with numpy, after checking that the
indexes account for every message in the chunk; otherwise, and in unchunked
files or files without a summary, records are walked one by one with
``struct.unpack_from``.  The payloads of one channel are kept together so
the caller can decode them in bulk.

Layout (MCAP spec, all integers little-endian): a record is ``opcode u8,
length u64, body``; strings are ``u32 length + UTF-8``; a Message body is
``channel_id u16, sequence u32, log_time u64, publish_time u64, data``.

Every problem with the bytes raises :class:`McapFormatError` with one line
saying what is wrong; the reader turns it into a ``HevvalInputError``.
"""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass, field
from typing import Callable, Iterator

import numpy as np

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_METADATA = 0x0C
OP_STATISTICS = 0x0B
OP_DATA_END = 0x0F

_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")
_MSG_HEAD = 9 + _MSG.size  # opcode + length + fixed message fields
_MSG_WHOLE = struct.Struct("<BQH4xQ8x")  # opcode, length, channel_id, log_time of a Message
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")
_FOOTER_LEN = 29  # opcode, length, summary_start u64, summary_offset_start u64, summary_crc u32


class McapFormatError(ValueError):
    """The bytes are not a readable MCAP file; the message is one line."""


@dataclass(frozen=True)
class SchemaRec:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelRec:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict


class ChannelMessages:
    """The messages of one channel, in file order: log times [ns] and payloads.

    Filled in blocks (one per chunk, or per run of loose messages).  For JSON
    channels (``sep = b","``) each block's payloads are kept as one comma-joined
    byte string, which is what the bulk JSON parse wants; CDR channels
    (``sep = b""``) keep them concatenated, with their lengths, for a numpy view;
    other encodings (``sep = None``) keep one payload per message.
    """

    def __init__(self, sep: bytes | None):
        self.sep = sep
        self._times: list = []  # np.uint64 arrays, one per block
        self._lens: list = []  # payload byte lengths, one array per block (for joined channels)
        self._parts: list = []  # joined: sep + payloads joined by sep; else lists of payloads
        self.t: list = []  # pending block of the linear scan: log times
        self.p: list = []  # ... and payloads
        self._count = 0

    @property
    def joined(self) -> bool:
        return self.sep is not None

    @property
    def count(self) -> int:
        """Number of messages, including the pending block."""
        return self._count + len(self.t)

    def flush(self) -> None:
        if self.t:
            self.add_block(np.array(self.t, dtype=np.uint64),
                           self.sep + self.sep.join(self.p) if self.joined else self.p,
                           np.fromiter(map(len, self.p), np.int64, len(self.p)) if self.joined else None)
            self.t, self.p = [], []

    def add_block(self, times, part, lengths=None) -> None:
        self._times.append(times)
        self._parts.append(part)
        if lengths is not None:
            self._lens.append(lengths)
        self._count += len(times)

    def payload_lengths(self) -> np.ndarray:
        """Byte length of every payload of a joined channel, file order."""
        self.flush()
        return np.concatenate(self._lens) if self._lens else np.zeros(0, np.int64)

    def log_times(self) -> np.ndarray:
        """Log times [ns] of all messages, uint64, file order."""
        self.flush()
        return np.concatenate(self._times) if self._times else np.zeros(0, np.uint64)

    def json_array(self) -> bytes:
        """All payloads as the text of one JSON array (JSON channels only)."""
        self.flush()
        body = b"".join(self._parts)
        return b"[" + body[1:] + b"]"

    def concatenated(self) -> bytes:
        """All payloads one after another (CDR channels only; :meth:`payload_lengths` splits them)."""
        self.flush()
        if self.sep != b"":
            raise TypeError("payloads of this channel are not kept concatenated")
        return b"".join(self._parts)

    def payloads(self) -> list:
        """All payloads, one bytes object per message."""
        self.flush()
        if self.sep == b"":
            data, ends = self.concatenated(), np.cumsum(self.payload_lengths()).tolist()
            return [data[a:b] for a, b in zip([0, *ends[:-1]], ends)]
        if self.joined:
            raise TypeError("payloads of a JSON channel are kept joined")
        return [p for part in self._parts for p in part]


#: how the payloads of a channel are kept, by message encoding (see :class:`ChannelMessages`)
SEPARATORS = {"json": b",", "cdr": b""}


@dataclass
class Scan:
    """What a full scan of a file found."""

    profile: str = ""
    library: str = ""
    schemas: dict = field(default_factory=dict)  # id -> SchemaRec
    channels: dict = field(default_factory=dict)  # id -> ChannelRec
    messages: dict = field(default_factory=dict)  # channel id -> ChannelMessages (kept channels)
    metadata: list = field(default_factory=list)  # (name, {key: value})
    message_count: int = 0  # all messages, kept or not
    indexed_chunks: int = 0  # chunks read through their message indexes (the rest: linear scan)
    min_log_time: int | None = None  # [ns], over all messages
    statistics_count: int | None = None  # message_count of the Statistics record, if any


def _string(buf, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > len(buf):
        raise struct.error("string past end of record")
    # invalid UTF-8 (a hostile or broken topic name) is kept as visible \\xNN escapes
    return bytes(buf[pos:pos + n]).decode("utf-8", "backslashreplace"), pos + n


def _string_map(buf, pos: int) -> tuple[dict, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    end = pos + n
    out = {}
    while pos < end:
        k, pos = _string(buf, pos)
        v, pos = _string(buf, pos)
        out[k] = v
    return out, end


def _parse_schema(body) -> SchemaRec:
    (sid,) = _U16.unpack_from(body, 0)
    name, p = _string(body, 2)
    enc, p = _string(body, p)
    (n,) = _U32.unpack_from(body, p)
    return SchemaRec(sid, name, enc, bytes(body[p + 4:p + 4 + n]))


def _parse_channel(body) -> ChannelRec:
    cid, sid = struct.unpack_from("<HH", body, 0)
    topic, p = _string(body, 4)
    enc, p = _string(body, p)
    meta, _ = _string_map(body, p)
    return ChannelRec(cid, sid, topic, enc, meta)


def _decompress(compression: str, data, size: int, offset: int) -> bytes:
    """A chunk's records, inflated through a stream that stops one byte past the
    declared ``size`` (so a chunk that lies about its size costs at most that)."""
    if compression == "":
        return bytes(data)
    try:
        if compression == "zstd":
            import zstandard

            # not ZstdDecompressor.decompress: it trusts the frame's own content size
            with zstandard.ZstdDecompressor().stream_reader(data, read_size=1 << 20) as r:
                return r.read(size + 1)
        if compression == "lz4":
            import lz4.frame

            return lz4.frame.LZ4FrameDecompressor().decompress(bytes(data), max_length=size + 1)
    except Exception as e:  # each library has its own error types
        raise McapFormatError(f"corrupt {compression} chunk at byte {offset}: {e}") from None
    raise McapFormatError(f"chunk at byte {offset}: compression '{compression}' not supported (zstd, lz4 or none)")


def _gather(u8: np.ndarray, at: np.ndarray, width: int, dtype: str) -> np.ndarray:
    """Little-endian integers of ``width`` bytes at byte offsets ``at``."""
    return u8[at[:, None] + np.arange(width)].copy().view(dtype).ravel()


def _check_chunk_size(scanner, size: int, offset: int) -> None:
    """A chunk's declared size against the block and per-file caps, before inflating it."""
    from hevval.core.limits import MAX_BLOCK, MAX_INFLATED

    if size > MAX_BLOCK.value:
        raise McapFormatError(f"chunk at byte {offset} declares {size} bytes of records, over the limit of "
                              f"{MAX_BLOCK.value:.0f} bytes for one inflated block ({MAX_BLOCK.how_to_raise()})")
    scanner.inflated += size
    if scanner.inflated > MAX_INFLATED.value:
        raise McapFormatError(f"chunks up to byte {offset} declare {scanner.inflated} bytes of records, over the "
                              f"limit of {MAX_INFLATED.value:.0f} bytes for an inflated file "
                              f"({MAX_INFLATED.how_to_raise()})")


class _Scanner:
    def __init__(self, keep: Callable[[ChannelRec], bool] | None, verify_crc: bool, use_index: bool = True):
        self.keep = keep
        self.verify_crc = verify_crc
        self.use_index = use_index
        self.scan = Scan()
        self.inflated = 0  # declared bytes of all chunks so far
        self._kept: dict[int, ChannelMessages | None] = {}  # channel id -> sink, None = skip
        self._pending = None  # (decompressed chunk, its file offset) awaiting its message indexes
        self._indexes: dict = {}  # channel id -> (log_time, offset) array of the pending chunk

    def _channel(self, ch: ChannelRec) -> None:
        self.scan.channels.setdefault(ch.id, ch)
        if ch.id not in self._kept:
            want = self.keep is None or self.keep(ch)
            sink = (self.scan.messages.setdefault(ch.id, ChannelMessages(SEPARATORS.get(ch.message_encoding)))
                    if want else None)
            self._kept[ch.id] = sink

    def records(self, buf, pos: int, end: int, top: bool) -> int:
        """Scan records in ``buf[pos:end]``; returns where scanning stopped
        (at the Footer for the top level).  The hot loop handles Message
        records inline, everything else goes through :meth:`_other`."""
        unpack_rec = _REC.unpack_from
        unpack_msg = _MSG_WHOLE.unpack_from
        kept = self._kept
        count = 0
        lo = self.scan.min_log_time  # only messages of skipped channels; kept ones: see scan()
        try:
            while pos < end:
                try:
                    # one unpack for opcode, length and the message fields; a short
                    # record at the very end of a buffer falls back to the header alone
                    op, ln, cid, lt = unpack_msg(buf, pos)
                except struct.error:
                    op, ln = unpack_rec(buf, pos)
                nxt = pos + 9 + ln
                if nxt > end:
                    where = "file" if top else "chunk"
                    raise McapFormatError(f"truncated or corrupt: record (opcode 0x{op:02x}) at byte {pos} "
                                          f"runs past the end of the {where}")
                if op == OP_MESSAGE:
                    if ln < _MSG.size:
                        raise McapFormatError(f"corrupt: message record at byte {pos} is too short")
                    count += 1
                    try:
                        sink = kept[cid]
                    except KeyError:
                        raise McapFormatError(f"message at byte {pos} on channel id {cid}, "
                                              f"which no Channel record defines before it") from None
                    if top and self._pending is not None:
                        self._finish_chunk()
                    if sink is not None:
                        sink.t.append(lt)
                        sink.p.append(buf[pos + _MSG_HEAD:nxt])
                    elif lo is None or lt < lo:
                        lo = lt
                elif top and op == OP_FOOTER:
                    if self._pending is not None:
                        self._finish_chunk()
                    return pos
                else:
                    self._other(op, memoryview(buf)[pos + 9:nxt], pos, top)
                pos = nxt
        except struct.error:
            raise McapFormatError(f"truncated or corrupt: bad record at byte {pos}") from None
        finally:
            # chunks recurse into this method: merge, do not overwrite, what they found
            self.scan.message_count += count
            cur = self.scan.min_log_time
            if lo is not None and (cur is None or lo < cur):
                self.scan.min_log_time = lo
        return pos

    def _other(self, op: int, body, offset: int, top: bool) -> None:
        s = self.scan
        if op == 0:  # the spec assigns 0x01-0x7F (format) and 0x80-0xFF (extensions), never 0x00:
            # a run of zero bytes (a zeroed or padded chunk) would otherwise be read 9 bytes at a time
            raise McapFormatError(f"corrupt: record with opcode 0x00 at byte {offset - 9}")
        if top and self._pending is not None:
            if op == OP_MESSAGE_INDEX:
                (cid,) = _U16.unpack_from(body, 0)
                (n,) = _U32.unpack_from(body, 2)
                if 6 + n > len(body) or n % 16:
                    raise McapFormatError(f"corrupt message index at byte {offset}")
                self._indexes[cid] = np.frombuffer(body, dtype="<u8", count=n // 8, offset=6).reshape(-1, 2)
                return
            self._finish_chunk()
        if op == OP_CHUNK:
            if not top:
                raise McapFormatError(f"chunk nested inside a chunk at byte {offset}")
            _t0, _t1, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
            compression, p = _string(body, _CHUNK_HEAD.size)
            (n,) = _U64.unpack_from(body, p)
            p += 8
            if p + n > len(body):
                raise McapFormatError(f"truncated or corrupt: chunk at byte {offset} is shorter than it says")
            _check_chunk_size(self, size, offset)
            data = _decompress(compression, body[p:p + n], size, offset)
            if len(data) != size:
                raise McapFormatError(f"corrupt chunk at byte {offset}: {len(data)} bytes after "
                                      f"decompression, header says {size}")
            if self.verify_crc and crc != 0 and zlib.crc32(data) != crc:
                raise McapFormatError(f"corrupt chunk at byte {offset}: CRC mismatch")
            for sink in s.messages.values():
                sink.flush()  # loose messages before this chunk stay before it
            if self.use_index:
                # its message indexes, if any, follow the chunk: wait for them
                self._pending, self._indexes = (data, offset), {}
            else:
                self.records(data, 0, len(data), top=False)
                for sink in s.messages.values():
                    sink.flush()
        elif op == OP_SCHEMA:
            sc = _parse_schema(body)
            s.schemas.setdefault(sc.id, sc)
        elif op == OP_CHANNEL:
            self._channel(_parse_channel(body))
        elif op == OP_HEADER:
            s.profile, p = _string(body, 0)
            s.library, _ = _string(body, p)
        elif op == OP_METADATA:
            name, p = _string(body, 0)
            meta, _ = _string_map(body, p)
            s.metadata.append((name, meta))
        elif op == OP_STATISTICS:
            (s.statistics_count,) = _U64.unpack_from(body, 0)
        # other records (indexes, attachments, summary offsets, data end) carry nothing we need

    def _finish_chunk(self) -> None:
        data, offset = self._pending
        indexes = self._indexes
        self._pending, self._indexes = None, {}
        if not (indexes and self._indexed(data, indexes)):
            self.records(data, 0, len(data), top=False)
        for sink in self.scan.messages.values():
            sink.flush()

    def _indexed(self, data: bytes, indexes: dict) -> bool:
        """Take the messages of a chunk straight from its message indexes.

        Every byte of the chunk is accounted for: the indexed records must be
        Message records on the indexed channel that do not overlap, and every
        region between them is scanned record by record and may hold anything
        but a Message (schemas and channels, typically at the start).  If any of
        that fails the chunk is read by the linear scan instead (which reports
        real corruption), so an index can make reading faster but never change
        what is read.
        """
        u8 = np.frombuffer(data, dtype=np.uint8)
        offs = np.concatenate([ix[:, 1] for ix in indexes.values()])
        want = np.concatenate([np.full(len(ix), cid, dtype=np.int64) for cid, ix in indexes.items()])
        if offs.size == 0 or int(offs.max()) > len(data) - _MSG_HEAD:
            return False
        order = np.argsort(offs, kind="stable")
        offs = offs[order].astype(np.int64)
        want = want[order]
        if np.any(u8[offs] != OP_MESSAGE):
            return False
        lens = _gather(u8, offs + 1, 8, "<u8")
        if np.any(lens < _MSG.size) or np.any(lens > len(data)):
            return False
        ends = offs + 9 + lens.astype(np.int64)
        cids = _gather(u8, offs + 9, 2, "<u2").astype(np.int64)
        if np.any(cids != want) or np.any(ends[:-1] > offs[1:]) or ends[-1] > len(data):
            return False
        # the regions around the indexed messages: records there must not be messages
        starts_gap = np.concatenate([[0], ends])
        ends_gap = np.concatenate([offs, [len(data)]])
        for a, b in zip(starts_gap[starts_gap < ends_gap].tolist(), ends_gap[starts_gap < ends_gap].tolist()):
            if not self._gap(data, a, b):
                return False
        kept = self._kept
        if any(c not in kept for c in indexes):
            return False  # the linear scan reports the undefined channel
        lts = _gather(u8, offs + 15, 8, "<u8")
        self.scan.message_count += int(offs.size)
        self.scan.indexed_chunks += 1
        skipped = [c for c in indexes if kept[c] is None]
        if skipped:
            lo = int(lts[np.isin(cids, skipped)].min())
            cur = self.scan.min_log_time
            if cur is None or lo < cur:
                self.scan.min_log_time = lo
        for cid in indexes:
            sink = kept[cid]
            if sink is None:
                continue
            sel = cids == cid
            o, e = offs[sel], ends[sel]
            spans = zip((o + _MSG_HEAD).tolist(), e.tolist())
            if sink.joined:
                sink.add_block(lts[sel], sink.sep + sink.sep.join([data[a:b] for a, b in spans]), e - o - _MSG_HEAD)
            else:
                sink.add_block(lts[sel], [data[a:b] for a, b in spans])
        return True

    def _gap(self, data: bytes, pos: int, end: int) -> bool:
        """Scan the non-indexed region ``data[pos:end]``; False if it holds a message
        or is not made of whole records."""
        while pos < end:
            if pos + 9 > end:
                return False
            op, ln = _REC.unpack_from(data, pos)
            nxt = pos + 9 + ln
            if op == OP_MESSAGE or nxt > end:
                return False
            self._other(op, memoryview(data)[pos + 9:nxt], pos, False)
            pos = nxt
        return True


def _load(path: str | os.PathLike) -> bytes:
    with open(path, "rb") as f:
        buf = f.read()
    if len(buf) == 0:
        raise McapFormatError("empty file")
    if buf[:8] != MAGIC:
        if len(buf) < 8 and MAGIC.startswith(buf):
            raise McapFormatError("truncated: file ends inside the MCAP magic")
        raise McapFormatError("not an MCAP file (bad magic bytes)")
    return buf


def scan(path: str | os.PathLike, keep: Callable[[ChannelRec], bool] | None = None,
         verify_crc: bool = True, use_index: bool = True) -> Scan:
    """Scan the whole file once.

    ``keep(channel)`` decides, when a channel is first defined, whether its
    payloads are collected (default: all).  Schemas, channels, metadata and the
    earliest log time [ns] are collected for every channel.  A file must end
    with a Footer and the closing magic; anything else (truncation, bad
    lengths, corrupt chunks) raises :class:`McapFormatError`.

    ``use_index``: take the messages of a chunk from the MessageIndex records
    that follow it (checked against the chunk; see :meth:`_Scanner._indexed`)
    rather than record by record; False forces the record-by-record scan.
    """
    buf = _load(path)
    sc = _Scanner(keep, verify_crc, use_index)
    _finish(buf, sc.records(buf, 8, len(buf), top=True))
    result = sc.scan
    for msgs in result.messages.values():
        if msgs.count:
            lo = int(msgs.log_times().min())
            if result.min_log_time is None or lo < result.min_log_time:
                result.min_log_time = lo
    if result.statistics_count is not None and result.statistics_count != result.message_count:
        raise McapFormatError(f"corrupt: Statistics record counts {result.statistics_count} messages, "
                              f"the file holds {result.message_count}")
    return result


class _FullScanner(_Scanner):
    """Scanner that keeps every field of every message, in file order."""

    def __init__(self):
        super().__init__(None, True, use_index=False)
        self.out: list = []

    def records(self, buf, pos: int, end: int, top: bool) -> int:
        try:
            while pos < end:
                op, ln = _REC.unpack_from(buf, pos)
                nxt = pos + 9 + ln
                if nxt > end:
                    raise McapFormatError(f"truncated or corrupt: record (opcode 0x{op:02x}) at byte {pos} "
                                          "runs past its end")
                if op == OP_MESSAGE:
                    cid, seq, lt, pt = _MSG.unpack_from(buf, pos + 9)
                    ch = self.scan.channels.get(cid)
                    if ch is None:
                        raise McapFormatError(f"message at byte {pos} on undefined channel id {cid}")
                    self.out.append((ch.topic, cid, lt, pt, seq, bytes(buf[pos + _MSG_HEAD:nxt])))
                elif top and op == OP_FOOTER:
                    return pos
                else:
                    self._other(op, memoryview(buf)[pos + 9:nxt], pos, top)
                pos = nxt
        except struct.error:
            raise McapFormatError(f"truncated or corrupt: bad record at byte {pos}") from None
        return pos


def _finish(buf: bytes, stop: int) -> None:
    if stop >= len(buf):
        raise McapFormatError(f"truncated: no Footer record (file ends at byte {len(buf)} "
                              "without the closing MCAP magic)")
    # the Footer's own length, not its fixed 20 bytes: records may carry extra
    # trailing data that readers must skip (the spec's forward compatibility)
    (ln,) = _U64.unpack_from(buf, stop + 1)
    if ln < _FOOTER_LEN - 9 or buf[stop + 9 + ln:] != MAGIC:
        raise McapFormatError("truncated or corrupt: Footer is not followed by the closing MCAP magic")


def iter_messages(path: str | os.PathLike) -> Iterator[tuple[str, int, int, int, int, bytes]]:
    """Every Message record of ``path`` in file order, as
    ``(topic, channel_id, log_time [ns], publish_time [ns], sequence, data)``.

    Same record parsing as :func:`scan` but one tuple per message (for tests
    and tools, not for reading runs).  The whole file is checked before the
    first message is yielded, so a corrupt file fails without partial output.
    """
    buf = _load(path)
    sc = _FullScanner()
    _finish(buf, sc.records(buf, 8, len(buf), top=True))
    yield from sc.out
