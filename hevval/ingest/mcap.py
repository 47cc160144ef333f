"""MCAP logs.

Native layout (what :func:`write` produces): JSON messages, one topic per
subsystem (``/engine``, ``/battery``, ... see :data:`hevval.core.channels.TOPICS`),
field names = the part of the canonical name after the subsystem
(``/battery`` carries ``current``, ``voltage``, ``soc``), SI units, log time
in ns.  The reader names each numeric field ``topic + "." + field`` (topic
without its leading slash, nested objects joined with "."), so a native file
yields canonical names directly and a mapping's ``source`` names are these
same paths (``"ecu/engine.rpm"``).

JSON (``message_encoding = "json"``) and protobuf (``"protobuf"`` with a
FileDescriptorSet schema) messages are decoded; strings and arrays are
skipped, booleans become 0/1.  An optional ``[mcap]`` section of the mapping
lists the topics to decode (``topics = ["/ecu/engine"]``); topics in other
encodings are an error only when they are needed.

Timing: a signal's times are ``(log_time - t0) / 1e9`` [s] where ``t0`` is the
earliest log time in the file, and ``RawLog.start_time = t0 / 1e9`` (POSIX s).
"""

from __future__ import annotations

import os
from itertools import chain
from operator import itemgetter

import numpy as np

from hevval.core.channels import TOPICS
from hevval.core.errors import HevvalInputError
from hevval.ingest._mcap_records import ChannelRec, McapFormatError, Scan, iter_messages, scan
from hevval.ingest.mapping import Mapping
from hevval.ingest.raw import RawLog
from hevval.core.run import Run, Signal

__all__ = ["read_raw", "write", "iter_messages"]

ENCODINGS = ("json", "protobuf")


# -- reading ------------------------------------------------------------------------------
def _topic_name(topic: str) -> str:
    return topic[1:] if topic.startswith("/") else topic


def _selector(mapping: Mapping | None, path):
    """Which channels to decode: ``[mcap] topics`` if given, else (with a
    mapping) the topics its sources name plus the native topics, else all."""
    if mapping is None:
        return None
    section = mapping.sections.get("mcap", {})
    if not isinstance(section, dict):
        raise HevvalInputError(mapping.path or path, "[mcap] must be a table")
    unknown = set(section) - {"topics"}
    if unknown:
        raise HevvalInputError(mapping.path or path, f"[mcap]: unknown key(s) {', '.join(sorted(unknown))}")
    topics = section.get("topics")
    if topics is not None:
        if not (isinstance(topics, list) and all(isinstance(t, str) for t in topics)):
            raise HevvalInputError(mapping.path or path, "[mcap] topics must be a list of topic names")
        names = {_topic_name(t) for t in topics}
        return lambda ch: _topic_name(ch.topic) in names
    sources = mapping.sources

    def needed(ch: ChannelRec) -> bool:
        name = _topic_name(ch.topic)
        return name in TOPICS or any(s.startswith(name + ".") for s in sources)

    return needed


def _flatten_columns(objs: list, times: np.ndarray, prefix: str, out: dict) -> None:
    """Numeric columns of a list of decoded JSON objects.

    Each key becomes ``prefix + key``; a key missing from some objects (or
    holding a non-number there) keeps only the times of the objects that carry
    a number.  Nested objects recurse with ``prefix + key + "."``.  One pass
    over all entries (not one per key: a log of 10^5 distinct keys must not
    cost 10^5 passes); more distinct names than :data:`hevval.core.limits.MAX_FIELDS`
    raise :class:`TooManyFields` as soon as they are seen.
    """
    if set(map(type, objs)) != {dict}:  # a message that is not an object has no fields
        idx = [i for i, o in enumerate(objs) if type(o) is dict]
        objs, times = [objs[i] for i in idx], times[idx]
        if not objs:
            return
    if _uniform_columns(objs, times, prefix, out):
        return
    from hevval.core.limits import MAX_FIELDS

    cap = MAX_FIELDS.value
    nums: dict = {}  # key -> ([object index], [value])
    subs: dict = {}  # key -> ([object index], [nested object])
    for i, o in enumerate(objs):
        for k, x in o.items():
            tx = type(x)
            if tx is float or tx is int or tx is bool:
                col = nums.get(k)
                if col is None:
                    if len(nums) + len(out) >= cap:
                        raise TooManyFields(cap)
                    col = nums[k] = ([], [])
                col[0].append(i)
                col[1].append(x)
            elif tx is dict:
                sub = subs.setdefault(k, ([], []))
                sub[0].append(i)
                sub[1].append(x)
    for k in dict.fromkeys([*nums, *subs]):
        if not isinstance(k, str):
            continue
        if k in nums:
            idx, vals = nums[k]
            t = times if len(idx) == len(objs) else times[np.asarray(idx, dtype=np.intp)]
            _add(out, prefix + k, t, np.array(vals, dtype=float))
        if k in subs:
            idx, sub = subs[k]
            _flatten_columns(sub, times[np.asarray(idx, dtype=np.intp)], prefix + k + ".", out)


class TooManyFields(Exception):
    """More distinct field names than :data:`hevval.core.limits.MAX_FIELDS`."""


def _uniform_columns(objs: list, times: np.ndarray, prefix: str, out: dict) -> bool:
    """The columnar fast path of :func:`_flatten_columns`, for objects that all
    have the same keys and only numbers (what :func:`write` and most loggers
    produce): one pass over the values into one array, instead of one pass
    per key.  Returns False (nothing added) for anything else, so the general
    path then gives the values by the same conversions."""
    keys = tuple(objs[0])
    if not keys or set(map(len, objs)) != {len(keys)} or not all(type(k) is str for k in keys):
        return False
    try:
        # equal sizes and every key found: the same key set, in whatever order
        rows = list(map(itemgetter(*keys), objs)) if len(keys) > 1 else [(d[keys[0]],) for d in objs]
    except KeyError:
        return False
    from hevval.core.limits import MAX_FIELDS

    if len(keys) + len(out) > MAX_FIELDS.value:
        raise TooManyFields(MAX_FIELDS.value)
    flat = list(chain.from_iterable(rows))
    if not set(map(type, flat)) <= {float, int, bool}:
        return False
    arr = np.array(flat, dtype=float).reshape(len(objs), len(keys))
    for j, k in enumerate(keys):
        _add(out, prefix + k, times, np.ascontiguousarray(arr[:, j]))
    return True


def _add(out: dict, name: str, t: np.ndarray, v: np.ndarray) -> None:
    if t.size == 0:
        return
    if name in out:  # the same topic on several channels: merge, ordered later
        t0, v0 = out[name]
        t, v = np.concatenate([t0, t]), np.concatenate([v0, v])
    out[name] = (t, v)


def _json_objects(path, topic: str, text: bytes, count: int, lengths: np.ndarray | None = None) -> list:
    """Decode ``text``, the JSON array of all ``count`` payloads of a channel."""
    import orjson

    # One parse for all messages of a channel: the per-call overhead of a JSON
    # parser is larger than the work on a ~200-byte message.
    try:
        objs = orjson.loads(text)
    except orjson.JSONDecodeError as e:
        raise HevvalInputError(path, f"topic {topic}: messages are not valid JSON ({e})") from None
    if len(objs) != count:
        # a payload like `1,2` would split into two array elements
        raise HevvalInputError(path, f"topic {topic}: a message holds more than one JSON value")
    if lengths is not None:
        from hevval.ingest._json_bounds import first_straddling

        i = first_straddling(text, lengths)
        if i is not None:
            raise HevvalInputError(path, f"topic {topic}: JSON payload of message {i} does not end at its "
                                         "message boundary (it runs on into the next message)")
    return objs


def _protobuf_decoder(path, ch: ChannelRec, sc: Scan):
    from mcap.records import Schema
    from mcap_protobuf.decoder import DecoderFactory

    sch = sc.schemas.get(ch.schema_id)
    if sch is None or sch.encoding != "protobuf":
        raise HevvalInputError(path, f"topic {ch.topic}: protobuf messages need a protobuf schema "
                                     f"(FileDescriptorSet), found {'none' if sch is None else repr(sch.encoding)}")
    try:
        decode = DecoderFactory().decoder_for("protobuf", Schema(id=sch.id, name=sch.name,
                                                                   encoding=sch.encoding, data=sch.data))
    except Exception as e:  # protobuf raises several types for a bad descriptor set
        raise HevvalInputError(path, f"topic {ch.topic}: unusable protobuf schema '{sch.name}': {e}") from None
    return decode


def _proto_dict(msg) -> dict:
    """Numeric fields of a protobuf message as a (nested) dict.

    Scalars without presence are always included (proto3 leaves zeros off
    the wire; they are still values); unset optional scalars and unset
    sub-messages are absent; repeated fields, strings and bytes are skipped.
    """
    from google.protobuf.descriptor import FieldDescriptor as F

    out = {}
    for f in msg.DESCRIPTOR.fields:
        repeated = getattr(f, "is_repeated", None)
        if repeated is None:  # protobuf < 5.29 has only the (later deprecated) label
            repeated = f.label == F.LABEL_REPEATED
        if repeated:
            continue
        if f.type in (F.TYPE_STRING, F.TYPE_BYTES):
            continue
        if f.type in (F.TYPE_MESSAGE, F.TYPE_GROUP):
            if msg.HasField(f.name):
                out[f.name] = _proto_dict(getattr(msg, f.name))
            continue
        if f.has_presence and not msg.HasField(f.name):
            continue
        out[f.name] = getattr(msg, f.name)
    return out


def _proto_objects(path, ch: ChannelRec, sc: Scan, payloads: list) -> list:
    decode = _protobuf_decoder(path, ch, sc)
    objs = []
    for i, p in enumerate(payloads):
        try:
            objs.append(_proto_dict(decode(p)))
        except Exception as e:  # DecodeError and friends
            raise HevvalInputError(path, f"topic {ch.topic}: protobuf message {i} does not decode: {e}") from None
    return objs


def read_raw(path: str | os.PathLike, mapping: Mapping | None = None, **_) -> RawLog:
    """Signals of an MCAP file under ``topic.field`` names.

    Parameters
    ----------
    path : MCAP file.
    mapping : optional mapping; its ``[mcap] topics`` (or, without that, its
        sources) restrict which topics are decoded.

    Returns
    -------
    RawLog with times [s] from the earliest log time in the file and
    ``start_time`` = that log time [s, POSIX].
    """
    keep = _selector(mapping, path)
    try:
        sc = scan(path, keep=keep)
    except McapFormatError as e:
        raise HevvalInputError(path, str(e)) from None
    except OSError as e:
        raise HevvalInputError(path, f"cannot read: {e.strerror or e}") from None
    if sc.message_count == 0:
        raise HevvalInputError(path, "no messages")
    listed = (mapping.sections.get("mcap", {}).get("topics") if mapping is not None else None) or []
    present = {_topic_name(c.topic) for c in sc.channels.values()}
    absent = [t for t in listed if _topic_name(t) not in present]
    if absent:
        raise HevvalInputError(mapping.path or path, f"[mcap] topics: {', '.join(absent)} not in {path} "
                                                     f"(it has: {', '.join(sorted(c.topic for c in sc.channels.values()))})")
    for cid, msgs in sc.messages.items():
        ch = sc.channels[cid]
        if msgs.count and ch.message_encoding not in ENCODINGS:
            raise HevvalInputError(path, f"topic {ch.topic}: message encoding '{ch.message_encoding}' not "
                                         f"supported (hevval decodes {' and '.join(ENCODINGS)}); list the topics "
                                         "to read in the mapping's [mcap] topics to skip it")
    t0 = sc.min_log_time
    cols: dict = {}
    for cid, msgs in sc.messages.items():
        if not msgs.count:
            continue
        ch = sc.channels[cid]
        # integer ns first, then seconds: exact for any absolute epoch
        ns = msgs.log_times() - np.uint64(t0)
        times = ns.astype(np.float64) / 1e9
        prefix = _topic_name(ch.topic) + "."
        if ch.message_encoding == "json":
            objs = _json_objects(path, ch.topic, msgs.json_array(), msgs.count, msgs.payload_lengths())
        else:
            objs = _proto_objects(path, ch, sc, msgs.payloads())
        try:
            _flatten_columns(objs, times, prefix, cols)
        except TooManyFields as e:
            from hevval.core.limits import MAX_FIELDS

            raise HevvalInputError(path, f"topic {ch.topic}: more than {e.args[0]:.0f} distinct numeric fields "
                                         f"in the log ({MAX_FIELDS.how_to_raise()})") from None
    if not cols:
        raise HevvalInputError(path, "no numeric fields in the messages read")
    signals = {}
    for name, (t, v) in cols.items():
        if t.size > 1 and np.any(np.diff(t) < 0):
            # chunks and channels need not be in time order; stable keeps ties in file order
            order = np.argsort(t, kind="stable")
            t, v = t[order], v[order]
        signals[name] = Signal(t, v)
    extra = {"topics": sorted({sc.channels[c].topic for c in sc.messages if sc.messages[c].count}),
             "metadata": {n: dict(m) for n, m in sc.metadata}}  # every metadata record, e.g. the emulated cycle
    meta = dict(next((m for n, m in sc.metadata if n == "hevval"), {}))
    start = t0 / 1e9
    if meta.get("start_time_known") == "false":
        start = None  # written by hevval from a run without a wall-clock start
    return RawLog(signals=signals, start_time=start, format="mcap", extra=extra)


# -- writing ------------------------------------------------------------------------------
def _topics_of(run: Run) -> dict[str, list[tuple[str, str]]]:
    """topic -> [(field, channel name)] in the run's (sorted) channel order."""
    out: dict[str, list[tuple[str, str]]] = {}
    for name in run.names:
        sub, sep, fld = name.partition(".")
        if not sep or not fld:
            raise ValueError(f"channel '{name}' is not 'subsystem.quantity': no MCAP field to put it in")
        out.setdefault("/" + sub, []).append((fld, name))
    order = {("/" + t): i for i, t in enumerate(TOPICS)}
    return dict(sorted(out.items(), key=lambda kv: (order.get(kv[0], len(order)), kv[0])))


def write(run: Run, path: str | os.PathLike, *, compression: str | None = "zstd", chunked: bool = True,
          summary: bool = True) -> None:
    """Write ``run`` in the native MCAP layout, atomically.

    Parameters
    ----------
    run : the run; every channel name must be ``subsystem.quantity``.
    path : output file.
    compression : ``"zstd"``, ``"lz4"`` or ``None`` (chunk compression).
    chunked : put messages in chunks (False: loose message records).
    summary : write the summary section (repeated schemas/channels,
        statistics, chunk and metadata indexes, summary offsets).

    One message per topic and sample, all of the topic's channels as fields
    (see :func:`write_streams` for times and number formats).
    """
    topics = _topics_of(run)
    streams = [(topic, run.t, {fld: run.data[name] for fld, name in fields}) for topic, fields in topics.items()]
    write_streams(path, streams, start_time=run.meta.start_time, compression=compression, chunked=chunked,
                  summary=summary, metadata={"hevval": {
                      "source": run.meta.source or "",
                      "sha256": run.meta.sha256 or "",
                      "start_time_known": "false" if run.meta.start_time is None else "true",
                  }})


def write_streams(path: str | os.PathLike, streams, *, start_time: float | None = None,
                  metadata: dict[str, dict[str, str]] | None = None, compression: str | None = "zstd",
                  chunked: bool = True, summary: bool = True, message_index: bool = True) -> None:
    """Write ``streams`` -- a list of ``(topic, stamps [s], {field: values})`` -- atomically.

    Log and publish times are ``round(start_time * 1e9) + round(stamp * 1e9)``
    [ns] (``start_time`` 0 when None); floats are stored in their shortest
    exact decimal form, NaN as null (read back as no sample).  ``metadata``
    maps MCAP metadata record names to string maps.  ``message_index=False``
    leaves out the per-chunk message indexes (16 bytes a message, about half of
    a compressed file of many small messages); chunk indexes and statistics stay.
    """
    from hevval.core.atomic import atomic_path
    from hevval.ingest import _bulkwrite

    if compression not in ("zstd", "lz4", None):
        raise ValueError(f"compression must be 'zstd', 'lz4' or None, got {compression!r}")
    base = 0 if start_time is None else int(round(start_time * 1e9))
    topics, fields_of = channel_plan(streams)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        _bulkwrite.write_mcap(f, streams, topics, fields_of, base, metadata=metadata, compression=compression,
                              chunked=chunked, summary=summary, message_index=message_index)


def channel_plan(streams) -> tuple[list[str], dict[str, list[str]]]:
    """The topics of ``streams`` in channel order (:data:`hevval.core.channels.TOPICS` first) and each
    topic's fields (a topic may carry several streams)."""
    fields_of: dict[str, list[str]] = {}
    for topic, _stamps, cols in streams:
        fields_of.setdefault(topic, [])
        fields_of[topic] += [f for f in cols if f not in fields_of[topic]]
    order = {("/" + t): i for i, t in enumerate(TOPICS)}
    return sorted(fields_of, key=lambda t: (order.get(t, len(order)), t)), fields_of
