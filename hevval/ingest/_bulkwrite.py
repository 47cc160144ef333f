"""MCAP written in bulk: the same bytes as the mcap library's writer, without a dict per message.

The mcap library's ``Writer.add_message`` loop (:mod:`hevval.ingest._mcap_loop`)
costs a Python dict, an orjson call and a dozen small writes per message; for
the HWFET run at 100 Hz (688 509 messages) that is most of the 6 s a write
took.  Here the records are built in place, a window of messages at a time:

* the values of a block of rows go through **one** orjson call on the flat
  float array (orjson formats a numpy float exactly as it formats a Python
  float, NaN and infinities as ``null``); the field names go in by turning each
  comma into a marker byte and one ``bytes.replace`` per field (:func:`_inner`);
* each record is three byte pieces -- its 31-byte head (opcode, length,
  channel, sequence, log and publish time, from one numpy structured array)
  with the object's opening ``{"k0":``, the inside, the closing ``}`` -- put
  in file order by list-slice assignment (streams on one time base) or through
  an object array (streams at different rates), and a chunk is one
  ``bytes.join``;
* chunks are cut where the library cuts them (after the message that takes the
  chunk past ``chunk_size``), compressed with the library's own calls
  (``zstandard.compress`` at :data:`ZSTD_LEVEL`, ``lz4.frame.compress``) and
  CRC-checked on worker threads (both release the GIL) while the next chunk is
  built.

The file is byte-identical to the library's for every option hevval uses
(compression zstd/lz4/none, chunked or not, with or without summary and
message indexes; ``tests/test_bulkwrite.py`` compares them).  Record layouts
are those of the MCAP specification (https://mcap.dev/spec); the library's
quirks are kept on purpose: schema and channel records go into the first
chunk, metadata records are written before the last, unfinished chunk, and
empty summary groups still get a summary offset.

Memory: a window (64 Ki messages) and a few chunks in flight, plus the file
order (about 50 bytes a message), whatever the length of the run.
"""

from __future__ import annotations

import struct
import zlib
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

MAGIC = b"\x89MCAP0\r\n"
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
MESSAGE_INDEX, CHUNK_INDEX, STATISTICS, METADATA, METADATA_INDEX, DATA_END, SUMMARY_OFFSET = \
    0x07, 0x08, 0x0B, 0x0C, 0x0D, 0x0F, 0x0E

#: a message record up to its payload: opcode, record length, channel, sequence, log time, publish time [ns]
MESSAGE_HEAD = np.dtype([("op", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4"),
                         ("log_time", "<u8"), ("publish_time", "<u8")])
WINDOW = 1 << 16       # messages built at once
BLOCK = 1024           # rows per orjson call
PIECES = 3             # byte pieces per message record (see _place)
MARKERS = 31           # fields a stream can have before _inner splits its numbers one by one
IN_FLIGHT = 3          # chunks compressed ahead of the file
#: zstd level of the chunks: 1, not the library's default 3 -- on hevval's records (float64 values
#: behind repeated heads) level 3 costs 1.6x the CPU for a file 0.5 % smaller (HWFET at 100 Hz:
#: 14.74 MB against 14.66 MB); readers see no difference
ZSTD_LEVEL = 1


@dataclass(frozen=True)
class ChannelSpec:
    """One MCAP channel and its schema, as both writers register them (built by
    :func:`hevval.ingest.mcap.channel_plan`): messages ``"json"`` with a ``"jsonschema"``, or
    ``"cdr"`` with a ``"ros2msg"`` definition whose float64 fields are the streams' fields, in order."""

    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema: bytes
    fields: tuple = ()
    metadata: dict = field(default_factory=dict)


def _record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


def _str(s: str) -> bytes:
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def _string_map(d: dict[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in d.items())
    return struct.pack("<I", len(body)) + body


class _Sink:
    """The output file and the position in it (the library asks ``tell()``; a FIFO cannot answer)."""

    def __init__(self, f):
        self.f, self.pos = f, 0

    def write(self, b) -> None:
        self.f.write(b)
        self.pos += len(b)


def _compress(data: bytes, compression: str) -> tuple[bytes, int]:
    if compression == "zstd":
        import zstandard

        packed = zstandard.compress(data, ZSTD_LEVEL)
    elif compression == "lz4":
        import lz4.frame

        packed = lz4.frame.compress(data)
    else:
        packed = data
    return packed, zlib.crc32(data)


def _inner(body: bytes, m: int, k: int, pre: list[bytes]) -> list[bytes]:
    """The inside of each row's JSON object, ``v0,"k1":v1,...``, from ``body`` -- the ``m`` rows'
    ``k`` numbers each, comma-separated, as orjson wrote them.

    Each comma becomes a marker byte saying which field follows (0 at a row's end); then one
    ``bytes.replace`` per field puts its key in, and a split at the row ends gives the rows.
    Control bytes never occur in orjson's numbers nor in its strings (it escapes them), so a
    marker cannot be confused; past :data:`MARKERS` fields, the numbers are split and re-joined."""
    if k <= MARKERS + 1:
        text = np.frombuffer(body + b",", np.uint8).copy()
        text[text == 44] = np.tile(np.append(np.arange(1, k, dtype=np.uint8), 0), m)
        text = text.tobytes()
        for j in range(1, k):
            text = text.replace(bytes((j,)), pre[j])
        return text.split(b"\0")[:-1]
    toks = body.split(b",")
    pieces: list = [b""] * (m * (2 * k - 1))
    for j in range(k):
        pieces[2 * j::2 * k - 1] = toks[j::k]
        if j:
            pieces[2 * j - 1::2 * k - 1] = [pre[j]] * m
    joined = b"".join(pieces)
    ends = np.cumsum([len(p) for p in pieces]).reshape(m, 2 * k - 1)[:, -1].tolist()
    return [joined[i:j] for i, j in zip([0, *ends[:-1]], ends)]


def _place(target: list, st: int, step: int, vals: np.ndarray, keys: list[bytes], channel: int,
           seq: np.ndarray, ns: np.ndarray) -> np.ndarray:
    """Put the message records of the rows of ``vals`` (rows x fields, float64) into ``target``,
    record ``i`` at ``st + i * step`` as three byte pieces: its 31-byte head with the JSON
    object's opening ``{"k0":``, the inside ``v0,"k1":v1,...`` and the closing ``}``.  Returns the
    records' lengths [bytes]."""
    import orjson

    n, k = vals.shape
    pre = [b"{" + keys[0] + b":"] + [b"," + key + b":" for key in keys[1:]] if k else [b"{"]
    head = np.empty(n, np.dtype(MESSAGE_HEAD.descr + [("open", f"S{len(pre[0])}")]))
    size = head.dtype.itemsize
    lengths = np.full(n, size + 1, np.int64)
    head["op"] = MESSAGE
    head["channel"] = channel
    head["sequence"] = seq
    head["log_time"] = ns
    head["publish_time"] = ns
    head["open"] = pre[0]
    for a in range(0, n, BLOCK):
        b = min(n, a + BLOCK)
        m, at, end = b - a, st + a * step, st + b * step
        if k:
            body = orjson.dumps(vals[a:b].reshape(-1), option=orjson.OPT_SERIALIZE_NUMPY)[1:-1]
            inner = _inner(body, m, k, pre)
            lengths[a:b] += np.fromiter(map(len, inner), np.int64, m)
            target[at + 1:end:step] = inner
        else:
            target[at + 1:end:step] = [b""] * m
        head["length"][a:b] = lengths[a:b] - 9
        hb = head[a:b].tobytes()
        target[at:end:step] = [hb[i:i + size] for i in range(0, m * size, size)]
    return lengths


_EMPTY = b""


def _place_cdr(target: list, st: int, step: int, vals: np.ndarray, channel: int, seq: np.ndarray,
               ns: np.ndarray) -> np.ndarray:
    """:func:`_place` for a CDR channel: record ``i`` is one piece -- head, the encapsulation header
    ``00 01 00 00`` and the row's float64 values, little-endian, from one numpy structured array
    (:mod:`hevval.ingest._ros2msg`: no padding between 8-byte fields) -- and two empty ones.
    Returns the records' lengths [bytes]."""
    from hevval.ingest._ros2msg import CDR_LE

    n, k = vals.shape
    rec = np.empty(n, np.dtype(MESSAGE_HEAD.descr + [("cdr", "S4"), ("values", "<f8", (k,))]))
    size = rec.dtype.itemsize
    rec["op"] = MESSAGE
    rec["length"] = size - 9
    rec["channel"] = channel
    rec["sequence"] = seq
    rec["log_time"] = ns
    rec["publish_time"] = ns
    rec["cdr"] = CDR_LE
    rec["values"] = vals
    for a in range(0, n, WINDOW):
        b = min(n, a + WINDOW)
        buf = rec[a:b].tobytes()
        at, end = st + a * step, st + b * step
        target[at:end:step] = [buf[i:i + size] for i in range(0, (b - a) * size, size)]
        target[at + 1:end:step] = [_EMPTY] * (b - a)
        target[at + 2:end:step] = [_EMPTY] * (b - a)
    return np.full(n, size, np.int64)


class _Order:
    """Every message in file order: by log time, ties by stream then row (the reference loop's order)."""

    def __init__(self, streams, base_ns: int, channel_of_stream: list[int]):
        ns, which, row = [], [], []
        for s, (_topic, stamps, _cols) in enumerate(streams):
            t = base_ns + np.round(np.asarray(stamps, dtype=float) * 1e9).astype(np.int64)
            ns.append(t)
            which.append(np.full(t.size, s, np.int64))
            row.append(np.arange(t.size))
        ns = np.concatenate(ns) if ns else np.empty(0, np.int64)
        which = np.concatenate(which) if which else np.empty(0, np.int64)
        row = np.concatenate(row) if row else np.empty(0, np.int64)
        if ns.size and ns.min() < 0:
            raise ValueError("MCAP log times must be >= 0 ns (start time plus stamps)")
        # the concatenation is in (stream, row) order, so a stable sort by time breaks ties as the loop does
        perm = np.argsort(ns, kind="stable")
        self.ns, self.stream, self.row = ns[perm], which[perm], row[perm]
        self.channel = np.asarray(channel_of_stream, np.int64)[self.stream] if perm.size else np.empty(0, np.int64)
        self.seq = np.empty(perm.size, np.int64)  # a counter per channel (topic), in file order
        for c in np.unique(self.channel):
            sel = self.channel == c
            self.seq[sel] = np.arange(np.count_nonzero(sel))
        self.positions = [np.flatnonzero(self.stream == s) for s in range(len(streams))]

    def __len__(self):
        return self.ns.size


def _windows(streams, order: _Order, cdr: list[bool]):
    """Yield ``(pieces, first, lengths)`` for successive windows of messages in file order: the
    records' byte pieces, the index of each record's first piece (one more at the end) and the
    records' lengths.  ``cdr[s]``: stream ``s`` is written as CDR (else JSON)."""
    keys = [[] if c else [_json_key(f) for f in cols] for (_t, _s, cols), c in zip(streams, cdr)]
    arrays = [[np.asarray(cols[f], dtype=float) for f in cols] for _t, _s, cols in streams]
    for a in range(0, len(order), WINDOW):
        b = min(len(order), a + WINDOW)
        first = np.arange(b - a + 1) * PIECES
        lens = np.empty(b - a, np.int64)
        merged: list = [b"}"] * int(first[-1])  # the streams' records interleaved in file order
        scattered = []
        for s, pos in enumerate(order.positions):
            lo, hi = np.searchsorted(pos, [a, b])
            if lo == hi:
                continue
            at = pos[lo:hi]
            rows = order.row[at]
            vals = np.empty((rows.size, len(arrays[s])))
            for j, col in enumerate(arrays[s]):
                vals[:, j] = col[rows]
            starts = first[at - a]
            if cdr[s]:
                place, args = _place_cdr, (vals, int(order.channel[at[0]]), order.seq[at], order.ns[at])
            else:
                place, args = _place, (vals, keys[s], int(order.channel[at[0]]), order.seq[at], order.ns[at])
            step = int(starts[1] - starts[0]) if starts.size > 1 else 1
            if np.all(np.diff(starts) == step):  # evenly spaced (streams on one time base): in place
                lens[at - a] = place(merged, int(starts[0]), step, *args)
            else:
                records: list = [b"}"] * (rows.size * PIECES)
                lens[at - a] = place(records, 0, PIECES, *args)
                scattered.append(((starts[:, None] + np.arange(PIECES)).ravel(), records))
        if scattered:  # streams at different rates: place their records through an object array
            merged = _objects(merged)
            for slots, records in scattered:
                merged[slots] = _objects(records)
            merged = merged.tolist()
        yield merged, first, lens


class _Uniform:
    """File order when every stream is its own CDR channel at the same non-decreasing stamps
    (a run: ``simulate``, ``ingest``): row by row, the streams in order within a row -- what
    :class:`_Order` finds by sorting, here without a sort."""

    def __init__(self, ns_rows: np.ndarray, channels: list[int]):
        s = len(channels)
        self.rows, self.width, self.channels = ns_rows, s, list(channels)
        self.ns = np.repeat(ns_rows, s)
        self.channel = np.tile(np.asarray(channels, np.int64), ns_rows.size)

    def __len__(self):
        return self.ns.size


def _uniform(streams, base_ns: int, channels: list[int]) -> _Uniform | None:
    """A :class:`_Uniform` order for ``streams`` if they qualify, else None."""
    if not streams or len(set(channels)) != len(channels):
        return None
    stamps = np.asarray(streams[0][1], dtype=float)
    if any(np.asarray(st, dtype=float).shape != stamps.shape or not np.array_equal(st, stamps)
           for _t, st, _c in streams[1:]):
        return None
    ns = base_ns + np.round(stamps * 1e9).astype(np.int64)
    if ns.size and ns.min() < 0:
        raise ValueError("MCAP log times must be >= 0 ns (start time plus stamps)")
    if ns.size > 1 and np.any(np.diff(ns) < 0):
        return None
    return _Uniform(ns, channels)


class _Contiguous:
    """A window's records as one buffer; sliced by message index like a list of pieces (one
    piece a message), it gives the one memoryview over those messages."""

    def __init__(self, buf, lens: np.ndarray):
        self.mv = memoryview(buf).cast("B")
        self.offsets = np.concatenate([[0], np.cumsum(lens)]).tolist()

    def __getitem__(self, sl: slice) -> list:
        return [self.mv[self.offsets[sl.start]:self.offsets[sl.stop]]]


def _uniform_windows(streams, order: _Uniform):
    """:func:`_windows` for a :class:`_Uniform` order: the records of a window of rows built in one
    byte matrix (a row: each stream's record, head + ``00 01 00 00`` + values), yielded as one
    buffer.  The constant bytes of a row come from one template; the sequence, the times and the
    values go in column by column through typed views of the matrix."""
    from hevval.ingest._ros2msg import CDR_LE

    sizes = [MESSAGE_HEAD.itemsize + 4 + 8 * len(cols) for _t, _s, cols in streams]
    template = np.zeros(sum(sizes), np.uint8)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int).tolist()
    head = np.zeros(1, MESSAGE_HEAD)
    for s, (o, size) in enumerate(zip(starts, sizes)):
        head["op"], head["length"], head["channel"] = MESSAGE, size - 9, order.channels[s]
        template[o:o + MESSAGE_HEAD.itemsize] = head.view(np.uint8)
        template[o + MESSAGE_HEAD.itemsize:o + MESSAGE_HEAD.itemsize + 4] = np.frombuffer(CDR_LE, np.uint8)
    at = {name: MESSAGE_HEAD.fields[name][1] for name in ("sequence", "log_time", "publish_time")}
    arrays = [[np.asarray(c, dtype=float) for c in cols.values()] for _t, _s, cols in streams]
    per_window = max(1, WINDOW // order.width)
    n = order.rows.size
    for a in range(0, n, per_window):
        b = min(n, a + per_window)
        out = np.empty((b - a, template.size), np.uint8)
        out[:] = template
        seq = np.arange(a, b, dtype="<u4")
        ns = order.rows[a:b].astype("<u8")
        for o, cols in zip(starts, arrays):
            out[:, o + at["sequence"]:o + at["sequence"] + 4].view("<u4")[:, 0] = seq
            out[:, o + at["log_time"]:o + at["log_time"] + 8].view("<u8")[:, 0] = ns
            out[:, o + at["publish_time"]:o + at["publish_time"] + 8].view("<u8")[:, 0] = ns
            if cols:
                v = out[:, o + MESSAGE_HEAD.itemsize + 4:o + MESSAGE_HEAD.itemsize + 4 + 8 * len(cols)].view("<f8")
                for j, col in enumerate(cols):
                    v[:, j] = col[a:b]
        lens = np.tile(np.asarray(sizes, np.int64), b - a)
        yield _Contiguous(out, lens), np.arange(lens.size + 1), lens


def _objects(items: list) -> np.ndarray:
    out = np.empty(len(items), object)
    out[:] = items
    return out


def _json_key(name: str) -> bytes:
    import orjson

    return orjson.dumps(name)


class _Chunks:
    """Cuts messages into chunks where the library does, compresses them on threads, writes them in order."""

    def __init__(self, sink: _Sink, compression: str, message_index: bool, chunk_size: int, prefix: bytes):
        self.sink, self.compression, self.message_index, self.size = sink, compression, message_index, chunk_size
        self.pool = ThreadPoolExecutor(max_workers=2)
        self.pending: deque = deque()
        self.indexes: list[bytes] = []  # chunk index records, for the summary
        self.count = 0
        self._reset(prefix)

    def _reset(self, prefix: bytes = b"") -> None:
        self.parts: list = [prefix] if prefix else []
        self.used = len(prefix)
        self.first = len(prefix)  # offset of the first message in the chunk
        self.lens: list = []
        self.start = None  # index of its first message in file order

    def add(self, pieces: list, first: np.ndarray, lens: np.ndarray, at: int, order: _Order) -> None:
        """Add the messages ``at .. at + len(lens)`` of ``order`` (as :func:`_windows` yields them)."""
        csum = np.cumsum(lens)
        i0 = 0
        while i0 < lens.size:
            base = csum[i0 - 1] if i0 else 0
            # the library closes a chunk after the message that takes it past its size
            j = int(np.searchsorted(csum, self.size - self.used + base, side="right"))
            end = min(j + 1, lens.size)
            self.parts.extend(pieces[first[i0]:first[end]])
            self.lens.append(lens[i0:end])
            self.start = at + i0 if self.start is None else self.start
            self.used += int(csum[end - 1] - base)
            if j < lens.size:
                self.finish(order)
            i0 = end

    def finish(self, order: _Order) -> None:
        """Close the chunk in progress (if it holds a message) and queue it for compression."""
        if self.start is None:
            return
        lens = np.concatenate(self.lens)
        sel = slice(self.start, self.start + lens.size)
        offsets = self.first + np.cumsum(lens) - lens
        data = b"".join(self.parts)
        self._reset()
        self.count += 1
        job = self.pool.submit(_compress, data, self.compression)
        self.pending.append((job, len(data), order.ns[sel], order.channel[sel], offsets))
        while len(self.pending) > IN_FLIGHT:
            self._write_one()

    def drain(self) -> None:
        while self.pending:
            self._write_one()

    def close(self) -> None:
        self.drain()
        self.pool.shutdown()

    def _write_one(self) -> None:
        job, usize, ns, chan, offsets = self.pending.popleft()
        packed, crc = job.result()
        t0, t1 = int(ns.min()), int(ns.max())
        name = "" if self.compression is None else self.compression
        body_head = struct.pack("<QQQI", t0, t1, usize, crc) + _str(name) + struct.pack("<Q", len(packed))
        start = self.sink.pos
        self.sink.write(struct.pack("<BQ", CHUNK, len(body_head) + len(packed)) + body_head)
        self.sink.write(packed)
        chunk_length = self.sink.pos - start
        index_offsets = []
        mi_start = self.sink.pos
        if self.message_index:
            ids, first = np.unique(chan, return_index=True)
            for c in ids[np.argsort(first)]:
                sel = chan == c
                pairs = np.empty((int(np.count_nonzero(sel)), 2), "<u8")
                pairs[:, 0], pairs[:, 1] = ns[sel], offsets[sel]
                index_offsets.append((int(c), self.sink.pos))
                self.sink.write(_record(MESSAGE_INDEX, struct.pack("<HI", int(c), pairs.nbytes) + pairs.tobytes()))
        self.indexes.append(_record(CHUNK_INDEX, struct.pack("<QQQQ", t0, t1, start, chunk_length)
                                    + struct.pack("<I", 10 * len(index_offsets))
                                    + b"".join(struct.pack("<HQ", c, o) for c, o in index_offsets)
                                    + struct.pack("<Q", self.sink.pos - mi_start) + _str(name)
                                    + struct.pack("<QQ", len(packed), usize)))


def write_mcap(f, streams, plan: list[ChannelSpec], stream_channel: list[int], base_ns: int, *, metadata=None,
               compression="zstd", chunked: bool = True, summary: bool = True, message_index: bool = True,
               chunk_size: int = 1024 * 1024) -> None:
    """Write ``streams`` -- ``[(topic, stamps [s], {field: values})]`` -- as MCAP to the binary file ``f``.

    ``plan`` lists the channels in registration order (each with its own schema) and
    ``stream_channel[s]`` the index in ``plan`` of stream ``s``'s channel; a CDR channel's streams
    carry exactly its fields, in order.  Log and publish times are ``base_ns + round(stamp * 1e9)``
    [ns].  The options are those of :func:`hevval.ingest.mcap.write_streams`; ``chunk_size``
    [bytes] as the library's ``Writer``.
    """
    for (_topic, _stamps, cols), c in zip(streams, stream_channel):
        spec = plan[c]
        if spec.message_encoding == "cdr" and tuple(cols) != tuple(spec.fields):
            raise ValueError(f"stream on {spec.topic}: fields {list(cols)} are not its CDR schema's {list(spec.fields)}")
    sink = _Sink(f)
    sink.write(MAGIC)
    sink.write(_record(HEADER, _str("") + _str("hevval")))
    schemas, channels, meta_index = [], [], []
    for i, spec in enumerate(plan, start=1):
        schemas.append(_record(SCHEMA, struct.pack("<H", i) + _str(spec.schema_name) + _str(spec.schema_encoding)
                               + struct.pack("<I", len(spec.schema)) + spec.schema))
        channels.append(_record(CHANNEL, struct.pack("<HH", i, i) + _str(spec.topic) + _str(spec.message_encoding)
                                + _string_map(spec.metadata)))
    registered = b"".join(s + c for s, c in zip(schemas, channels))
    cdr = [plan[c].message_encoding == "cdr" for c in stream_channel]

    order = _uniform(streams, base_ns, [c + 1 for c in stream_channel]) if all(cdr) else None
    windows = _windows
    if order is None:
        order = _Order(streams, base_ns, [c + 1 for c in stream_channel])
    else:
        windows = lambda st, o, _cdr: _uniform_windows(st, o)  # noqa: E731
    chunks = _Chunks(sink, compression, message_index and summary, chunk_size, registered) if chunked else None
    if not chunked:
        sink.write(registered)
    try:
        at = 0
        for pieces, first, lens in windows(streams, order, cdr):
            if chunks is not None:
                chunks.add(pieces, first, lens, at, order)
            elif isinstance(pieces, _Contiguous):
                sink.write(pieces.mv)
            else:
                sink.write(b"".join(pieces))
            at += lens.size
        if chunks is not None:
            chunks.drain()
        # the library writes metadata as it comes, before the chunk still open at finish()
        for name, values in (metadata or {}).items():
            rec = _record(METADATA, _str(name) + _string_map({k: str(v) for k, v in values.items()}))
            meta_index.append(_record(METADATA_INDEX, struct.pack("<QQ", sink.pos, len(rec)) + _str(name)))
            sink.write(rec)
        if chunks is not None:
            chunks.finish(order)
            chunks.drain()
    finally:
        if chunks is not None:
            chunks.close()
    sink.write(_record(DATA_END, struct.pack("<I", 0)))
    _summary(sink, order, schemas, channels, chunks, meta_index, len(metadata or {}), summary)


def _summary(sink: _Sink, order: _Order, schemas, channels, chunks, meta_index, n_metadata: int,
             summary: bool) -> None:
    """Summary section (schemas, channels, statistics, indexes, summary offsets), footer and magic."""
    start = sink.pos
    groups = []
    if summary:
        ids, first = np.unique(order.channel, return_index=True)
        by_first = ids[np.argsort(first)]
        counts = [(int(c), int(np.count_nonzero(order.channel == c))) for c in by_first]
        t0, t1 = (int(order.ns.min()), int(order.ns.max())) if len(order) else (0, 0)
        stats = _record(STATISTICS, struct.pack("<QHIIIIQQ", len(order), len(schemas), len(channels), 0, n_metadata,
                                                chunks.count if chunks else 0, t0, t1)
                        + struct.pack("<I", 10 * len(counts)) + b"".join(struct.pack("<HQ", c, n) for c, n in counts))
        groups = [(SCHEMA, schemas), (CHANNEL, channels), (STATISTICS, [stats]),
                  (CHUNK_INDEX, chunks.indexes if chunks else []), (0x0A, []), (METADATA_INDEX, meta_index)]
    body, offsets = [], []
    pos = start
    for op, records in groups:
        group = b"".join(records)
        offsets.append(_record(SUMMARY_OFFSET, struct.pack("<BQQ", op, pos, len(group))))
        body.append(group)
        pos += len(group)
    offset_start = pos if summary else 0
    data = b"".join(body + offsets)
    summary_start = start if data else 0
    crc = zlib.crc32(struct.pack("<BQQQ", FOOTER, 20, summary_start, offset_start), zlib.crc32(data))
    sink.write(data)
    sink.write(_record(FOOTER, struct.pack("<QQI", summary_start, offset_start, crc)))
    sink.write(MAGIC)
