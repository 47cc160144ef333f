"""The reference MCAP writer: the mcap library's own ``Writer.add_message`` loop.

This is how hevval wrote MCAP before :mod:`hevval.ingest._bulkwrite`: one
Python dict and one orjson payload per message, handed to
``mcap.writer.Writer``.  It is kept, unused by the commands, as the
independent reference the bulk writer must match byte for byte
(``tests/test_bulkwrite.py``) and as the baseline of
``benchmarks/bench_write.py``.  Arguments as :func:`hevval.ingest._bulkwrite.write_mcap`.
"""

from __future__ import annotations

import numpy as np


def write_mcap(f, streams, topics, fields_of, base_ns, *, metadata=None, compression="zstd", chunked=True,
               summary=True, message_index=True, chunk_size=1024 * 1024) -> None:
    import orjson
    from mcap.writer import CompressionType, IndexType, Writer

    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, None: CompressionType.NONE}
    # one (time, channel, payload) list for all streams, sorted by time (stable: stream order breaks ties)
    events = []
    for k, (topic, stamps, cols) in enumerate(streams):
        ns = base_ns + np.round(np.asarray(stamps, dtype=float) * 1e9).astype(np.int64)
        keys = list(cols)
        rows = zip(*[np.asarray(cols[f], dtype=float).tolist() for f in keys]) if keys else ([] for _ in ns)
        payloads = [orjson.dumps({f: (None if v != v or v in (float("inf"), float("-inf")) else v)
                                  for f, v in zip(keys, row)}) for row in rows]
        events.append((ns, np.full(ns.size, k), topic, payloads))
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
    cid = {}
    for topic in topics:
        schema = {"type": "object", "title": topic,
                  "properties": {fld: {"type": "number"} for fld in fields_of[topic]}}
        sid = w.register_schema(name=topic.lstrip("/") or topic, encoding="jsonschema", data=orjson.dumps(schema))
        cid[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
    seq = dict.fromkeys(topics, 0)
    for j in perm.tolist():
        ns, _k, topic, payloads = events[which[j]]
        i = index[j]
        w.add_message(channel_id=cid[topic], log_time=int(ns[i]), data=payloads[i], publish_time=int(ns[i]),
                      sequence=seq[topic])
        seq[topic] += 1
    for name, values in (metadata or {}).items():
        w.add_metadata(name, {k: str(v) for k, v in values.items()})
    w.finish()
