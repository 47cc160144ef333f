"""The reference MCAP writer: the mcap library's own ``Writer.add_message`` loop.

This is how hevval wrote MCAP before :mod:`hevval.ingest._bulkwrite`: one
Python dict per message, turned into its payload by an independent encoder --
orjson for JSON channels, the ``mcap-ros2-support`` package's own CDR
serializer (what ROS 2 tools write with) for CDR channels -- and handed to
``mcap.writer.Writer`` (whose zstd call is given hevval's level,
:data:`hevval.ingest._bulkwrite.ZSTD_LEVEL`, for the loop).  It is kept, unused by the commands, as the
independent reference the bulk writer must match byte for byte
(``tests/test_bulkwrite.py``) and as the baseline of
``benchmarks/bench_write.py``.  Arguments as :func:`hevval.ingest._bulkwrite.write_mcap`.
"""

from __future__ import annotations

import numpy as np


def _encoder(spec):
    """payload of one message (a dict of the stream's fields) on the channel ``spec``."""
    import orjson

    if spec.message_encoding == "json":
        return lambda obj: orjson.dumps({f: (None if v != v or v in (float("inf"), float("-inf")) else v)
                                         for f, v in obj.items()})
    from mcap_ros2._dynamic import serialize_dynamic

    encode = serialize_dynamic(spec.schema_name, spec.schema.decode())[spec.schema_name]

    def nested(obj: dict):  # "engine.speed" -> {"engine": {"speed": ...}}, as the ros2msg definition nests it
        out: dict = {}
        for k, v in obj.items():
            head, dot, rest = k.partition(".")
            if dot:
                out.setdefault(head, {})[rest] = v
            else:
                out[k] = v
        return encode(out)

    return nested


class _ZstdAtLevel:
    """The ``zstandard`` module as the library's writer sees it during the loop: ``compress`` at
    hevval's level (the library calls ``zstandard.compress(data)``, level 3)."""

    def __init__(self, module, level: int):
        self._module, self._level = module, level

    def compress(self, data):
        return self._module.compress(data, self._level)

    def __getattr__(self, name):
        return getattr(self._module, name)


def write_mcap(f, streams, plan, stream_channel, base_ns, *, metadata=None, compression="zstd", chunked=True,
               summary=True, message_index=True, chunk_size=1024 * 1024) -> None:
    import mcap.writer as library

    from hevval.ingest._bulkwrite import ZSTD_LEVEL

    real = library.zstandard
    library.zstandard = _ZstdAtLevel(real, ZSTD_LEVEL)
    try:
        _write(f, streams, plan, stream_channel, base_ns, metadata, compression, chunked, summary, message_index,
               chunk_size)
    finally:
        library.zstandard = real


def _write(f, streams, plan, stream_channel, base_ns, metadata, compression, chunked, summary, message_index,
           chunk_size) -> None:
    from mcap.writer import CompressionType, IndexType, Writer

    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, None: CompressionType.NONE}
    # one (time, channel, payload) list for all streams, sorted by time (stable: stream order breaks ties)
    events = []
    for k, (topic, stamps, cols) in enumerate(streams):
        ns = base_ns + np.round(np.asarray(stamps, dtype=float) * 1e9).astype(np.int64)
        keys = list(cols)
        rows = zip(*[np.asarray(cols[f], dtype=float).tolist() for f in keys]) if keys else ([] for _ in ns)
        encode = _encoder(plan[stream_channel[k]])
        payloads = [encode(dict(zip(keys, row))) for row in rows]
        events.append((ns, np.full(ns.size, k), stream_channel[k], payloads))
    all_ns = np.concatenate([e[0] for e in events]) if events else np.empty(0, np.int64)
    which = np.concatenate([e[1] for e in events]) if events else np.empty(0, int)
    index = np.concatenate([np.arange(e[0].size) for e in events]) if events else np.empty(0, int)
    perm = np.lexsort((index, which, all_ns))

    w = Writer(f, chunk_size=chunk_size, compression=comp[compression], use_chunking=chunked,
               index_types=(IndexType.ALL if message_index else IndexType.ALL & ~IndexType.MESSAGE)
               if summary else IndexType.NONE,
               repeat_channels=summary, repeat_schemas=summary, use_statistics=summary,
               use_summary_offsets=summary)
    w.start(profile="", library="hevval")
    cid = []
    for spec in plan:
        sid = w.register_schema(name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema)
        cid.append(w.register_channel(topic=spec.topic, message_encoding=spec.message_encoding, schema_id=sid,
                                      metadata=dict(spec.metadata)))
    seq = [0] * len(plan)
    for j in perm.tolist():
        ns, _k, c, payloads = events[which[j]]
        i = index[j]
        w.add_message(channel_id=cid[c], log_time=int(ns[i]), data=payloads[i], publish_time=int(ns[i]),
                      sequence=seq[c])
        seq[c] += 1
    for name, values in (metadata or {}).items():
        w.add_metadata(name, {k: str(v) for k, v in values.items()})
    w.finish()
