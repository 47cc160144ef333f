"""MCAP logs.

Native layout (what :func:`write` produces): one topic per subsystem
(``/engine``, ``/battery``, ... see :data:`hevval.core.channels.TOPICS`), one
message per topic and sample, field names = the part of the canonical name
after the subsystem (``/battery`` carries ``current``, ``voltage``, ``soc``),
SI units (named in the schema), log time in ns.  Messages are ROS 2 CDR with a
``ros2msg`` definition per topic (:mod:`hevval.ingest._ros2msg`; binary, what
Foxglove and every rosbag2 reader decode) or, with ``encoding="json"``, JSON
with a JSON Schema.  The reader names each numeric field ``topic + "." +
field`` (topic without its leading slash, nested objects joined with "."; a
channel's ``hevval.prefix`` metadata replaces the topic), so a native file
yields canonical names directly and a mapping's ``source`` names are these
same paths (``"ecu/engine.rpm"``).

JSON (``message_encoding = "json"``), CDR (``"cdr"`` with a ``ros2msg``
schema) and protobuf (``"protobuf"`` with a FileDescriptorSet schema)
messages are decoded; strings and arrays are skipped, booleans become 0/1.
Units declared by a schema (JSON Schema ``"unit"``, ros2msg ``# [unit]``)
go to ``RawLog.extra["units"]``.  An optional ``[mcap]`` section of the mapping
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

ENCODINGS = ("json", "protobuf", "cdr")


# -- reading ------------------------------------------------------------------------------
def _topic_name(topic: str) -> str:
    return topic[1:] if topic.startswith("/") else topic


def _prefix(ch: ChannelRec) -> str:
    """What a channel's fields are named after: its topic without the leading slash, or what its
    ``hevval.prefix`` metadata says -- a subsystem (emulate's per-device topics) or nothing (the
    ``/run`` record, whose nested fields are the canonical names themselves)."""
    named = ch.metadata.get(PREFIX_KEY)
    if isinstance(named, str) and named.isprintable():
        return named
    return _topic_name(ch.topic)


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
        name = _prefix(ch)
        return name in TOPICS or name == "" or any(s.startswith(name + ".") for s in sources)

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


def _ros2_schema(path, ch: ChannelRec, sc: Scan):
    sch = sc.schemas.get(ch.schema_id)
    if sch is None or sch.encoding != "ros2msg":
        raise HevvalInputError(path, f"topic {ch.topic}: CDR messages need a ros2msg schema, found "
                                     f"{'none' if sch is None else repr(sch.encoding)}")
    return sch


def _ros2_dict(msg) -> dict:
    """Numeric fields of a message decoded by mcap-ros2-support, nested messages as dicts
    (strings, arrays and byte blobs skipped, as for protobuf)."""
    out = {}
    for name in getattr(msg, "__slots__", ()):
        v = getattr(msg, name, None)
        if type(v) in (int, float, bool):
            out[name] = v
        elif hasattr(v, "__slots__") and not isinstance(v, (str, bytes, list, tuple)):
            out[name] = _ros2_dict(v)
    return out


def _cdr_columns(path, ch: ChannelRec, sc: Scan, msgs, times: np.ndarray, prefix: str, out: dict) -> bool:
    """Columns of a CDR channel whose records have one fixed layout of primitives (what hevval and
    most loggers of scalar signals write), decoded with one numpy view; False (nothing added) for
    anything else, which then goes through the general decoder."""
    from hevval.ingest import _ros2msg

    sch = _ros2_schema(path, ch, sc)
    _units, layout = _ros2msg.parse(sch.data.decode("utf-8", "replace"))
    lengths = msgs.payload_lengths()
    if layout is None or lengths.size == 0 or np.any(lengths != lengths[0]) or lengths[0] < 4 + layout.size:
        return False
    data = np.frombuffer(msgs.concatenated(), np.uint8).reshape(lengths.size, int(lengths[0]))
    head = data[:, :2]
    if np.any(head[:, 0] != 0) or np.any(head != head[0]) or head[0, 1] not in (0, 1):
        return False  # not plain CDR (XCDR2, parameter lists): the general decoder says what it can
    from hevval.core.limits import MAX_FIELDS

    if len(layout.names) + len(out) > MAX_FIELDS.value:
        raise TooManyFields(MAX_FIELDS.value)
    for name, v in layout.decode(data[:, 4:], big_endian=head[0, 1] == 0).items():
        _add(out, prefix + name, times, v)
    return True


def _cdr_objects(path, ch: ChannelRec, sc: Scan, payloads: list) -> list:
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    sch = _ros2_schema(path, ch, sc)
    try:
        decode = DecoderFactory().decoder_for("cdr", Schema(id=sch.id, name=sch.name, encoding=sch.encoding,
                                                            data=sch.data))
    except Exception as e:  # the definition parser raises several types
        raise HevvalInputError(path, f"topic {ch.topic}: unusable ros2msg schema '{sch.name}': {e}") from None
    if decode is None:
        raise HevvalInputError(path, f"topic {ch.topic}: ros2msg schema '{sch.name}' cannot be decoded")
    objs = []
    for i, p in enumerate(payloads):
        try:
            objs.append(_ros2_dict(decode(p)))
        except Exception as e:  # struct errors, bad lengths, ...
            raise HevvalInputError(path, f"topic {ch.topic}: CDR message {i} does not decode: {e}") from None
    return objs


def schema_units(sch) -> dict[str, str]:
    """The unit of each top-level field a schema declares: a JSON Schema property's ``"unit"``, a
    ros2msg field's ``# [unit]`` comment; only units hevval knows (:mod:`hevval.core.units`)."""
    from hevval.core import units

    found: dict = {}
    if sch is None:
        return {}
    try:
        if sch.encoding == "jsonschema":
            import orjson

            props = orjson.loads(sch.data).get("properties", {})
            found = {k: v.get("unit") for k, v in props.items() if isinstance(v, dict) and isinstance(v.get("unit"), str)}
        elif sch.encoding == "ros2msg":
            from hevval.ingest import _ros2msg

            found, _ = _ros2msg.parse(sch.data.decode("utf-8", "replace"))
    except Exception:  # a schema that does not parse carries no units; its messages say what is wrong
        return {}
    out = {}
    for k, u in found.items():
        try:
            units.normalize(u)
        except units.UnitError:
            continue
        out[k] = u
    return out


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
    units_found: dict = {}
    for cid, msgs in sc.messages.items():
        if not msgs.count:
            continue
        ch = sc.channels[cid]
        # integer ns first, then seconds: exact for any absolute epoch
        ns = msgs.log_times() - np.uint64(t0)
        times = ns.astype(np.float64) / 1e9
        prefix = _prefix(ch) + "." if _prefix(ch) else ""
        for k, u in schema_units(sc.schemas.get(ch.schema_id)).items():
            units_found[prefix + k] = u
        try:
            if ch.message_encoding == "cdr" and _cdr_columns(path, ch, sc, msgs, times, prefix, cols):
                continue
            if ch.message_encoding == "json":
                objs = _json_objects(path, ch.topic, msgs.json_array(), msgs.count, msgs.payload_lengths())
            elif ch.message_encoding == "cdr":
                objs = _cdr_objects(path, ch, sc, msgs.payloads())
            else:
                objs = _proto_objects(path, ch, sc, msgs.payloads())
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
    units_found = {k: u for k, u in units_found.items() if k in signals}
    if units_found:  # the schemas' units: what a mapping without `unit` converts from, what inspect shows
        extra["units"] = units_found
    meta = dict(next((m for n, m in sc.metadata if n == "hevval"), {}))
    start = t0 / 1e9
    if meta.get("start_time_known") == "false":
        start = None  # written by hevval from a run without a wall-clock start
    return RawLog(signals=signals, start_time=start, format="mcap", extra=extra)


# -- writing ------------------------------------------------------------------------------
#: message encodings :func:`write` can produce; "cdr" (ROS 2 ``ros2msg`` + CDR) is the default
WRITE_ENCODINGS = ("cdr", "json")
#: channel metadata key naming what the fields of a topic are prefixed with, when that is not the topic:
#: a subsystem (emulate's per-device topics) or "" (the run record's nested fields are canonical names)
PREFIX_KEY = "hevval.prefix"
#: the topic of a run written as CDR: one record a sample, a nested message per subsystem
RUN_TOPIC = "/run"


def check_encoding(encoding: str) -> None:
    """Refuse an MCAP message encoding hevval does not write (exit 2, before any work)."""
    if encoding not in WRITE_ENCODINGS:
        raise HevvalInputError(None, f"--mcap-encoding {encoding}: not an encoding hevval writes "
                                     f"({' or '.join(WRITE_ENCODINGS)})")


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


def run_streams(run: Run, encoding: str = "cdr") -> tuple[list, dict[str, str]]:
    """The streams :func:`write` writes for ``run`` and the prefixes of their topics.

    JSON: a topic per subsystem.  CDR: one :data:`RUN_TOPIC` record of every subsystem whose
    names ROS 2 allows (:func:`hevval.ingest._ros2msg.field_ok`); any other keeps its own topic,
    written as JSON."""
    from hevval.ingest._ros2msg import field_ok

    topics = _topics_of(run)
    if encoding != "cdr":
        return [(topic, run.t, {fld: run.data[name] for fld, name in fields})
                for topic, fields in topics.items()], {}
    record, others = {}, []
    for topic, fields in topics.items():
        if field_ok(topic[1:]) and all(field_ok(f) for f, _n in fields):
            record.update({name: run.data[name] for _f, name in fields})
        else:
            others.append((topic, run.t, {fld: run.data[name] for fld, name in fields}))
    return ([(RUN_TOPIC, run.t, record)] if record else []) + others, ({RUN_TOPIC: ""} if record else {})


def run_units(run: Run) -> dict[str, str]:
    """The SI unit of every channel of ``run`` that has one: the canonical table's, else the unit
    the mapping converted a custom channel to (``meta.extra["unit_sources"]``)."""
    from hevval.core.channels import unit_of

    sources = run.meta.extra.get("unit_sources", {}) if isinstance(run.meta.extra, dict) else {}
    out = {}
    for name in run.names:
        u = unit_of(name) or (sources.get(name) or {}).get("to")
        if u:
            out[name] = str(u)
    return out


def write(run: Run, path: str | os.PathLike, *, compression: str | None = "zstd", chunked: bool = True,
          summary: bool = True, encoding: str = "cdr") -> None:
    """Write ``run`` in the native MCAP layout, atomically.

    Parameters
    ----------
    run : the run; every channel name must be ``subsystem.quantity``.
    path : output file.
    compression : ``"zstd"``, ``"lz4"`` or ``None`` (chunk compression).
    chunked : put messages in chunks (False: loose message records).
    summary : write the summary section (repeated schemas/channels,
        statistics, chunk, message and metadata indexes, summary offsets).
    encoding : ``"cdr"`` (ROS 2 message definitions + CDR, binary; the default) or ``"json"``
        (JSON messages with a JSON Schema, as hevval wrote before).

    CDR: one message per sample on :data:`RUN_TOPIC` carrying every channel (a nested message
    per subsystem: Foxglove's path ``/run.battery.voltage`` is channel ``battery.voltage``).
    JSON: one message per topic and sample, one topic per subsystem.  Each field's SI unit is in
    the schema (see :func:`write_streams` for times and number formats).
    """
    streams, prefixes = run_streams(run, encoding)
    write_streams(path, streams, start_time=run.meta.start_time, compression=compression, chunked=chunked,
                  summary=summary, encoding=encoding, units=run_units(run), prefixes=prefixes, metadata={"hevval": {
                      "source": run.meta.source or "",
                      "sha256": run.meta.sha256 or "",
                      "start_time_known": "false" if run.meta.start_time is None else "true",
                  }})


def write_streams(path: str | os.PathLike, streams, *, start_time: float | None = None,
                  metadata: dict[str, dict[str, str]] | None = None, compression: str | None = "zstd",
                  chunked: bool = True, summary: bool = True, message_index: bool = True,
                  encoding: str = "cdr", units: dict[str, str] | None = None,
                  prefixes: dict[str, str] | None = None) -> None:
    """Write ``streams`` -- a list of ``(topic, stamps [s], {field: values})`` -- atomically.

    Log and publish times are ``round(start_time * 1e9) + round(stamp * 1e9)``
    [ns] (``start_time`` 0 when None).  ``encoding="cdr"``: each value is its
    float64 bytes (NaN stays NaN); ``"json"``: floats in their shortest exact
    decimal form, NaN and infinities as null (read back as no sample).  Either
    way a file reads back bit for bit.  ``metadata`` maps MCAP metadata record
    names to string maps; ``units`` maps channel names (``subsystem.field``) to
    their unit for the schemas (canonical channels have theirs already);
    ``prefixes`` names the subsystem of a topic that is not ``/<subsystem>``
    (written as channel metadata ``hevval.prefix``, read back as the channels'
    prefix).  ``message_index=False`` leaves out the per-chunk message indexes
    (which Foxglove's reader needs: only for tests of other writers' files).
    """
    from hevval.core.atomic import atomic_path
    from hevval.ingest import _bulkwrite

    if compression not in ("zstd", "lz4", None):
        raise ValueError(f"compression must be 'zstd', 'lz4' or None, got {compression!r}")
    base = 0 if start_time is None else int(round(start_time * 1e9))
    plan, stream_channel = channel_plan(streams, encoding, units, prefixes)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        _bulkwrite.write_mcap(f, streams, plan, stream_channel, base, metadata=metadata, compression=compression,
                              chunked=chunked, summary=summary, message_index=message_index)


def channel_plan(streams, encoding: str = "cdr", units: dict[str, str] | None = None,
                 prefixes: dict[str, str] | None = None):
    """The channels of ``streams`` and the channel of each stream: ``(plan, stream_channel)``.

    One channel per topic, :data:`hevval.core.channels.TOPICS` first, each with its own schema
    naming every field with its unit and description (:data:`hevval.core.channels.CHANNELS`,
    or ``units``).  JSON: a topic's schema lists the fields of all its streams.  CDR: a topic's
    streams must carry the same fields (a record has one layout); a topic without fields or with a
    field name ROS 2 does not allow (:func:`hevval.ingest._ros2msg.field_ok`) is written as JSON.
    """
    from hevval.core.channels import CHANNELS
    from hevval.ingest import _ros2msg
    from hevval.ingest._bulkwrite import ChannelSpec

    if encoding not in WRITE_ENCODINGS:
        raise ValueError(f"MCAP encoding must be one of {', '.join(WRITE_ENCODINGS)}, got {encoding!r}")
    units, prefixes = units or {}, prefixes or {}
    fields_of: dict[str, list[str]] = {}
    for topic, _stamps, cols in streams:
        fields_of.setdefault(topic, [])
        fields_of[topic] += [f for f in cols if f not in fields_of[topic]]
    order = {("/" + t): i for i, t in enumerate(TOPICS)}
    order[RUN_TOPIC] = -1
    topics = sorted(fields_of, key=lambda t: (order.get(t, len(order)), t))
    plan, index, taken = [], {}, set()
    for topic in topics:
        prefix = prefixes.get(topic, _topic_name(topic))
        meta = {PREFIX_KEY: prefix} if topic in prefixes else {}

        def about(fld):
            name = f"{prefix}.{fld}" if prefix else fld
            ch = CHANNELS.get(name)
            return (ch.unit if ch else units.get(name)), (ch.description if ch else None)

        fields = fields_of[topic]
        binary = encoding == "cdr" and bool(fields) and all(_ros2msg.field_ok(p) for f in fields for p in f.split("."))
        if binary:
            for t, _s, cols in streams:
                if t == topic and list(cols) != fields:
                    raise ValueError(f"topic {topic}: streams with different fields ({list(cols)} and {fields}) "
                                     "cannot share a CDR record; give them their own topics")
            text = _ros2msg.definition([(f, *about(f)) for f in fields], title=f"hevval {topic}: SI units")
            plan.append(ChannelSpec(topic, "cdr", _ros2msg.type_name(topic, taken), "ros2msg", text.encode(),
                                    tuple(fields), meta))
        else:
            import orjson

            props = {}
            for f in fields:
                unit, description = about(f)
                props[f] = {"type": "number", **({"unit": unit} if unit else {}),
                            **({"description": description} if description else {})}
            schema = orjson.dumps({"type": "object", "title": topic, "properties": props})
            plan.append(ChannelSpec(topic, "json", topic.lstrip("/") or topic, "jsonschema", schema,
                                    tuple(fields), meta))
        index[topic] = len(plan) - 1
    return plan, [index[topic] for topic, _s, _c in streams]
