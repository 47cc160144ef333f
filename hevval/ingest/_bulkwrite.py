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
  (``zstandard.compress``, ``lz4.frame.compress``) and CRC-checked on worker
  threads (both release the GIL) while the next chunk is built.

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

        packed = zstandard.compress(data)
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


def _windows(streams, order: _Order):
    """Yield ``(pieces, first, lengths)`` for successive windows of messages in file order: the
    records' byte pieces, the index of each record's first piece (one more at the end) and the
    records' lengths."""
    keys = [[_json_key(f) for f in cols] for _t, _s, cols in streams]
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
            args = (vals, keys[s], int(order.channel[at[0]]), order.seq[at], order.ns[at])
            step = int(starts[1] - starts[0]) if starts.size > 1 else 1
            if np.all(np.diff(starts) == step):  # evenly spaced (streams on one time base): in place
                lens[at - a] = _place(merged, int(starts[0]), step, *args)
            else:
                records: list = [b"}"] * (rows.size * PIECES)
                lens[at - a] = _place(records, 0, PIECES, *args)
                scattered.append(((starts[:, None] + np.arange(PIECES)).ravel(), records))
        if scattered:  # streams at different rates: place their records through an object array
            merged = _objects(merged)
            for slots, records in scattered:
                merged[slots] = _objects(records)
            merged = merged.tolist()
        yield merged, first, lens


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


def write_mcap(f, streams, topics, fields_of, base_ns: int, *, metadata=None, compression="zstd",
               chunked: bool = True, summary: bool = True, message_index: bool = True,
               chunk_size: int = 1024 * 1024) -> None:
    """Write ``streams`` -- ``[(topic, stamps [s], {field: values})]`` -- as MCAP to the binary file ``f``.

    ``topics`` lists every topic in channel order and ``fields_of[topic]`` its
    fields (for the JSON schema); log and publish times are ``base_ns +
    round(stamp * 1e9)`` [ns].  The options are those of
    :func:`hevval.ingest.mcap.write_streams`; ``chunk_size`` [bytes] as the
    library's ``Writer``.
    """
    import orjson

    sink = _Sink(f)
    sink.write(MAGIC)
    sink.write(_record(HEADER, _str("") + _str("hevval")))
    schemas, channels, meta_index = [], [], []
    cid = {}
    for i, topic in enumerate(topics, start=1):
        schema = {"type": "object", "title": topic, "properties": {fld: {"type": "number"} for fld in fields_of[topic]}}
        data = orjson.dumps(schema)
        schemas.append(_record(SCHEMA, struct.pack("<H", i) + _str(topic.lstrip("/") or topic) + _str("jsonschema")
                               + struct.pack("<I", len(data)) + data))
        channels.append(_record(CHANNEL, struct.pack("<HH", i, i) + _str(topic) + _str("json") + _string_map({})))
        cid[topic] = i
    registered = b"".join(s + c for s, c in zip(schemas, channels))

    order = _Order(streams, base_ns, [cid[topic] for topic, _s, _c in streams])
    chunks = _Chunks(sink, compression, message_index and summary, chunk_size, registered) if chunked else None
    if not chunked:
        sink.write(registered)
    try:
        at = 0
        for pieces, first, lens in _windows(streams, order):
            if chunks is not None:
                chunks.add(pieces, first, lens, at, order)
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
