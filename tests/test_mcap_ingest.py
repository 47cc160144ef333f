"""MCAP reader and writer: round trips, multi-rate logs, protobuf, bad input."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hevval import ingest
from hevval.core.errors import HevvalInputError
from hevval.ingest import delimited as csv_io
from hevval.ingest import mapping as mapping_mod
from hevval.ingest import mcap as mcap_io
from hevval.ingest._mcap_records import scan
from hevval.core.run import Run, RunMeta

START = 1_760_000_000.25  # POSIX s


def sample_run(n=400, rate=20.0, seed=0, start=START) -> Run:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    data = {
        "engine.speed": 100 + 30 * np.sin(t / 3) + rng.normal(0, 0.1, n),
        "engine.torque": rng.normal(80, 20, n),
        "engine.mode": np.floor(t / 4) % 3,
        "motor.torque": rng.normal(0, 50, n),
        "battery.current": rng.normal(0, 40, n),
        "battery.voltage": 350 + rng.normal(0, 1, n),
        "battery.soc": 0.6 - t * 1e-4,
        "amt.gear": np.clip(np.floor(t / 3), 0, 6),
        "vehicle.speed": np.abs(10 * np.sin(t / 7)),
        "rig.coolant_temp": 90 + rng.normal(0, 0.5, n),  # subsystem outside TOPICS
    }
    return Run.from_arrays(t, data, meta=RunMeta(start_time=start))


def raw_writer(buf, compression="zstd"):
    from mcap.writer import CompressionType, Writer

    comp = {"zstd": CompressionType.ZSTD, None: CompressionType.NONE}[compression]
    w = Writer(buf, compression=comp)
    w.start()
    return w


def json_channel(w, topic):
    sid = w.register_schema(topic.strip("/"), "jsonschema", b'{"type":"object"}')
    return w.register_channel(topic, "json", sid)


# -- round trips ------------------------------------------------------------------------
VARIANTS = {
    "chunked-zstd": dict(compression="zstd"),
    "chunked-lz4": dict(compression="lz4"),
    "unchunked": dict(compression=None, chunked=False),
    "no-summary": dict(summary=False),
}


@pytest.mark.parametrize("kw", VARIANTS.values(), ids=VARIANTS.keys())
def test_round_trip_equals_csv(tmp_path, kw):
    run = sample_run()
    mcap_io.write(run, tmp_path / "r.mcap", **kw)
    csv_io.write(run, tmp_path / "r.csv")
    a = ingest.read(tmp_path / "r.mcap")
    b = ingest.read(tmp_path / "r.csv")
    assert a.names == b.names == run.names
    assert np.array_equal(a.t, b.t)
    for n in run.names:
        assert np.array_equal(a[n], b[n]), n
        assert np.array_equal(a[n], run[n]), n
    assert a.meta.start_time == pytest.approx(START, abs=1e-6)
    assert a.meta.extra["format"] == "mcap"


def test_written_file_layout_json(tmp_path):
    """JSON layout as the mcap library sees it: JSON Schemas with units, topics, metadata, times."""
    from mcap.reader import make_reader

    run = sample_run(n=50)
    path = tmp_path / "r.mcap"
    mcap_io.write(run, path, encoding="json")
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == {"/engine", "/motor", "/battery", "/amt", "/vehicle", "/rig"}
        batt = topics["/battery"]
        schema = summary.schemas[batt.schema_id]
        assert schema.encoding == "jsonschema" and batt.message_encoding == "json"
        props = json.loads(schema.data)["properties"]
        assert props["current"] == {"type": "number", "unit": "A",
                                    "description": "pack current, positive = charging (eq. 11)"}
        assert {k: v["unit"] for k, v in props.items()} == {"current": "A", "soc": "1", "voltage": "V"}
        assert json.loads(summary.schemas[topics["/rig"].schema_id].data)["properties"] == {
            "coolant_temp": {"type": "number"}}  # a custom channel of unknown unit: none claimed
        msgs = [(c.topic, m) for _, c, m in reader.iter_messages(topics=["/battery"])]
        meta = {r.name: r.metadata for r in reader.iter_metadata()}
    assert len(msgs) == 50
    ns0 = round(START * 1e9)
    assert [m.log_time for _, m in msgs[:3]] == [ns0, ns0 + 50_000_000, ns0 + 100_000_000]
    assert all(m.publish_time == m.log_time for _, m in msgs)
    first = json.loads(msgs[0][1].data)
    assert first == {"current": run["battery.current"][0], "soc": run["battery.soc"][0],
                     "voltage": run["battery.voltage"][0]}
    assert meta["hevval"]["start_time_known"] == "true"


def test_written_file_layout_cdr(tmp_path):
    """CDR layout as the mcap library and mcap-ros2-support see it: one /run record a sample, a
    nested message per subsystem, units in the ros2msg definition, indexes for every chunk."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    run = sample_run(n=50)
    path = tmp_path / "r.mcap"
    mcap_io.write(run, path)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        (chan,) = summary.channels.values()
        schema = summary.schemas[chan.schema_id]
        assert (chan.topic, chan.message_encoding, chan.metadata) == ("/run", "cdr", {"hevval.prefix": ""})
        assert (schema.name, schema.encoding) == ("hevval_msgs/msg/Run", "ros2msg")
        text = schema.data.decode()
        assert "float64 current  # [A] pack current, positive = charging (eq. 11)" in text
        assert "MSG: hevval_msgs/Battery" in text and "hevval_msgs/Battery battery" in text
        assert all(len(ix.message_index_offsets) == 1 for ix in summary.chunk_indexes)
        msgs = [(m, d) for _, _c, m, d in reader.iter_decoded_messages()]
    ns0 = round(START * 1e9)
    assert [m.log_time for m, _ in msgs[:3]] == [ns0, ns0 + 50_000_000, ns0 + 100_000_000]
    assert [m.sequence for m, _ in msgs] == list(range(50))
    for i in (0, 17, 49):
        d = msgs[i][1]
        assert d.battery.current == run["battery.current"][i] and d.rig.coolant_temp == run["rig.coolant_temp"][i]
        assert d.engine.mode == run["engine.mode"][i] and d.amt.gear == run["amt.gear"][i]
    raw = ingest.read_raw(path)[0]
    assert sorted(raw.signals) == run.names
    assert raw.extra["units"] == {n: u for n, u in mcap_io.run_units(run).items()}


def test_a_subsystem_ros2_cannot_name_keeps_its_own_json_topic(tmp_path):
    run = sample_run(n=30)
    odd = Run.from_arrays(run.t, {**run.data, "Rig2.Coolant-T": np.arange(30.0)}, meta=run.meta)
    mcap_io.write(odd, tmp_path / "o.mcap")
    sc = scan(tmp_path / "o.mcap")
    assert sorted((c.topic, c.message_encoding) for c in sc.channels.values()) == [("/Rig2", "json"), ("/run", "cdr")]
    back = ingest.read(tmp_path / "o.mcap")
    assert back.names == odd.names and np.array_equal(back["Rig2.Coolant-T"], np.arange(30.0))


def test_metadata_and_unknown_start(tmp_path):
    run = sample_run(n=40, start=None)
    run = Run(run.t, run.data, run.kinds, RunMeta(source="bench/x.csv", sha256="ab" * 32))
    mcap_io.write(run, tmp_path / "r.mcap")
    sc = scan(tmp_path / "r.mcap")
    assert ("hevval", {"source": "bench/x.csv", "sha256": "ab" * 32, "start_time_known": "false"}) in sc.metadata
    assert ingest.read(tmp_path / "r.mcap").meta.start_time is None


def test_writer_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="compression"):
        mcap_io.write(sample_run(n=10), tmp_path / "r.mcap", compression="gzip")
    bad = Run.from_arrays(np.arange(3.0), {"nodot": np.zeros(3)})
    with pytest.raises(ValueError, match="nodot"):
        mcap_io.write(bad, tmp_path / "r.mcap")
    assert not (tmp_path / "r.mcap").exists()  # atomic: nothing left behind


@pytest.mark.parametrize("encoding,per_sample", [("json", 6), ("cdr", 1)])
def test_indexed_and_linear_paths_agree(tmp_path, encoding, per_sample):
    """Messages taken from the message indexes equal those of the record-by-record scan."""
    run = sample_run(n=3000 if encoding == "json" else 20_000)
    mcap_io.write(run, tmp_path / "r.mcap", encoding=encoding)
    fast = scan(tmp_path / "r.mcap")
    slow = scan(tmp_path / "r.mcap", use_index=False)
    assert fast.indexed_chunks > 1 and slow.indexed_chunks == 0
    assert fast.message_count == slow.message_count == len(run) * per_sample
    assert fast.min_log_time == slow.min_log_time == round(START * 1e9)
    for cid, m in fast.messages.items():
        s = slow.messages[cid]
        assert np.array_equal(m.log_times(), s.log_times())
        assert np.array_equal(m.payload_lengths(), s.payload_lengths())
        if encoding == "json":
            assert m.json_array() == s.json_array()
        else:
            assert m.concatenated() == s.concatenated() and m.payloads() == s.payloads()
    # without message indexes the linear scan reads the chunks
    mcap_io.write(run, tmp_path / "n.mcap", summary=False)
    assert scan(tmp_path / "n.mcap").indexed_chunks == 0


# -- layouts the writer does not produce --------------------------------------------------
def test_multi_rate_topics_on_one_base(tmp_path):
    buf = io.BytesIO()
    w = raw_writer(buf)
    bat, amt = json_channel(w, "/battery"), json_channel(w, "/amt")
    ns0 = 1_700_000_000_000_000_000
    for i in range(1001):  # 10 s at 100 Hz
        w.add_message(bat, ns0 + i * 10_000_000, json.dumps({"current": 2.0 * i / 100}).encode(), ns0)
        if i % 10 == 0:  # 10 Hz
            w.add_message(amt, ns0 + i * 10_000_000, json.dumps({"gear": i // 200}).encode(), ns0)
    w.finish()
    path = tmp_path / "m.mcap"
    path.write_bytes(buf.getvalue())
    raw, _ = ingest.read_raw(path)
    assert raw.signals["battery.current"].t.size == 1001 and raw.signals["amt.gear"].t.size == 101
    assert raw.start_time == ns0 / 1e9
    run = ingest.read(path)
    assert run.rate == pytest.approx(20.0) and len(run) == 201
    assert np.allclose(run["battery.current"], 2.0 * run.t, atol=1e-12)  # linear in t: interpolation exact
    assert np.array_equal(run["amt.gear"], np.floor(run.t / 2 + 1e-9))  # held, not interpolated


def test_fields_nested_bools_strings_and_sparse(tmp_path):
    buf = io.BytesIO()
    w = raw_writer(buf, compression=None)
    ch = json_channel(w, "/ecu/engine")
    for i in range(10):
        msg = {"rpm": 1000 + i, "ok": i % 2 == 0, "name": "ecu", "pos": {"x": i / 10, "tag": "a"}, "arr": [1, 2]}
        if i % 3 == 0:
            msg["temp"] = 80.5 + i
        w.add_message(ch, i * 1_000_000, json.dumps(msg).encode(), 0)
    w.finish()
    path = tmp_path / "e.mcap"
    path.write_bytes(buf.getvalue())
    sig = ingest.read_raw(path)[0].signals
    assert set(sig) == {"ecu/engine.rpm", "ecu/engine.ok", "ecu/engine.pos.x", "ecu/engine.temp"}
    assert np.array_equal(sig["ecu/engine.ok"].v, [1, 0] * 5)
    assert np.array_equal(sig["ecu/engine.pos.x"].v, np.arange(10) / 10)
    assert np.array_equal(sig["ecu/engine.temp"].t, [0, 0.003, 0.006, 0.009])
    assert np.array_equal(sig["ecu/engine.temp"].v, [80.5, 83.5, 86.5, 89.5])
    assert np.array_equal(sig["ecu/engine.rpm"].t, np.arange(10) / 1000)


def _protobuf_file(path):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fdp = descriptor_pb2.FileDescriptorProto(name="ecu.proto", package="bench", syntax="proto3")
    sub = fdp.message_type.add(name="Pos")
    sub.field.add(name="x", number=1, type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
                  label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL)
    m = fdp.message_type.add(name="Engine")
    F = descriptor_pb2.FieldDescriptorProto
    for num, (name, typ) in enumerate([("rpm", F.TYPE_DOUBLE), ("torque", F.TYPE_FLOAT), ("on", F.TYPE_BOOL),
                                       ("label", F.TYPE_STRING), ("count", F.TYPE_UINT32)], start=1):
        m.field.add(name=name, number=num, type=typ, label=F.LABEL_OPTIONAL)
    m.field.add(name="pos", number=6, type=F.TYPE_MESSAGE, type_name=".bench.Pos", label=F.LABEL_OPTIONAL)
    m.field.add(name="hist", number=7, type=F.TYPE_DOUBLE, label=F.LABEL_REPEATED)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    Engine = message_factory.GetMessageClass(pool.FindMessageTypeByName("bench.Engine"))
    fds = descriptor_pb2.FileDescriptorSet(file=[fdp])

    buf = io.BytesIO()
    w = raw_writer(buf)
    sid = w.register_schema("bench.Engine", "protobuf", fds.SerializeToString())
    ch = w.register_channel("/ecu/engine", "protobuf", sid)
    for i in range(40):  # 20 Hz, 2 s
        msg = Engine(rpm=1000.0 + 10 * i, torque=0.5 * i, on=i % 2 == 1, label="x", count=i, hist=[1.0])
        msg.pos.x = i / 4
        w.add_message(ch, 5_000_000_000 + i * 50_000_000, msg.SerializeToString(), 0)
    w.finish()
    path.write_bytes(buf.getvalue())


def test_protobuf_through_mapping(tmp_path):
    path = tmp_path / "p.mcap"
    _protobuf_file(path)
    sig = ingest.read_raw(path)[0].signals
    # proto3 zero values (rpm of message 0 is not zero, on=False and count=0 are) still count
    assert set(sig) == {"ecu/engine.rpm", "ecu/engine.torque", "ecu/engine.on", "ecu/engine.count",
                        "ecu/engine.pos.x"}
    assert sig["ecu/engine.on"].v.size == 40 and sig["ecu/engine.on"].v[:2].tolist() == [0, 1]
    m = mapping_mod.from_dict({"channels": {
        "engine.speed": {"source": "ecu/engine.rpm", "unit": "rpm"},
        "engine.torque": "ecu/engine.torque",
    }})
    run = ingest.read(path, mapping=m)
    assert run.names == ["engine.speed", "engine.torque"]
    assert len(run) == 40
    assert np.allclose(run["engine.speed"], (1000 + 10 * np.arange(40)) * 2 * np.pi / 60)
    assert np.array_equal(run["engine.torque"], 0.5 * np.arange(40))


def test_unsupported_encoding_only_when_needed(tmp_path):
    buf = io.BytesIO()
    w = raw_writer(buf)
    bat = json_channel(w, "/battery")
    sid = w.register_schema("sensor_msgs/Image", "ros1msg", b"uint8[] data")
    cam = w.register_channel("/camera", "ros1", sid)
    for i in range(20):
        w.add_message(bat, i * 50_000_000, json.dumps({"soc": 0.5 + i / 1000}).encode(), 0)
        w.add_message(cam, i * 50_000_000, b"\x00\x00\x00\x00", 0)
    w.finish()
    path = tmp_path / "c.mcap"
    path.write_bytes(buf.getvalue())
    with pytest.raises(HevvalInputError, match=r"topic /camera: message encoding 'ros1' not supported") as e:
        ingest.read(path)
    assert str(path) in str(e.value)
    m = mapping_mod.from_dict({"mcap": {"topics": ["/battery"]}})
    assert ingest.read(path, mapping=m).names == ["battery.soc"]
    # a mapping that names only native topics does not need /camera either
    m2 = mapping_mod.from_dict({"channels": {"battery.soc": "battery.soc"}})
    assert ingest.read(path, mapping=m2).names == ["battery.soc"]
    with pytest.raises(HevvalInputError, match=r"\[mcap\] topics: /gps not in .*c.mcap"):
        ingest.read(path, mapping=mapping_mod.from_dict({"mcap": {"topics": ["/battery", "/gps"]}}))
    with pytest.raises(HevvalInputError, match=r"\[mcap\] topics must be a list"):
        ingest.read(path, mapping=mapping_mod.from_dict({"mcap": {"topics": "/battery"}}))


# -- bad input ----------------------------------------------------------------------------
def assert_input_error(path, match, **kw):
    with pytest.raises(HevvalInputError, match=match) as e:
        ingest.read(path, **kw)
    assert str(path) in str(e.value)
    assert "\n" not in str(e.value)


def test_empty_file(tmp_path):
    p = tmp_path / "e.mcap"
    p.write_bytes(b"")
    assert_input_error(p, "empty file")
    with pytest.raises(HevvalInputError, match="empty file"):
        mcap_io.read_raw(p)  # also when called without the dispatcher's check


def test_garbage_and_bad_magic(tmp_path):
    p = tmp_path / "g.mcap"
    p.write_bytes(np.random.default_rng(3).bytes(5000))
    assert_input_error(p, "not an MCAP file")
    p.write_bytes(b"\x89MCA")
    assert_input_error(p, "truncated")


@pytest.mark.parametrize("kw", VARIANTS.values(), ids=VARIANTS.keys())
def test_truncated_file_is_an_error(tmp_path, kw):
    """Chosen behaviour: a file without its Footer and closing magic is refused,
    even when a linear scan could still recover complete messages, because a
    silently shortened run would validate a model against part of a test."""
    p = tmp_path / "t.mcap"
    mcap_io.write(sample_run(), p, **kw)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    assert_input_error(p, "truncated")
    p.write_bytes(data[:-3])  # only the closing magic damaged
    assert_input_error(p, "truncated")


@pytest.mark.parametrize("encoding", ["json", "cdr"])
def test_corrupt_chunk(tmp_path, encoding):
    p = tmp_path / "c.mcap"
    run = sample_run()
    mcap_io.write(run, p, compression=None, encoding=encoding)
    data = bytearray(p.read_bytes())
    # inside a chunk (a JSON payload, or the float64 bytes of a CDR record): caught by its CRC
    i = data.index(b'{"mode"') + 3 if encoding == "json" else data.index(np.float64(run["battery.voltage"][7]).tobytes())
    data[i] ^= 0x20
    p.write_bytes(bytes(data))
    assert_input_error(p, "CRC mismatch")


def test_no_messages(tmp_path):
    buf = io.BytesIO()
    w = raw_writer(buf)
    json_channel(w, "/battery")
    w.finish()
    p = tmp_path / "n.mcap"
    p.write_bytes(buf.getvalue())
    assert_input_error(p, "no messages")


def test_invalid_json_payload(tmp_path):
    buf = io.BytesIO()
    w = raw_writer(buf)
    ch = json_channel(w, "/battery")
    for i, payload in enumerate([b'{"soc":0.5}', b'{"soc":', b'{"soc":0.7}']):
        w.add_message(ch, i, payload, 0)
    w.finish()
    p = tmp_path / "j.mcap"
    p.write_bytes(buf.getvalue())
    assert_input_error(p, "topic /battery: messages are not valid JSON")


def test_mapping_names_absent_field(tmp_path):
    p = tmp_path / "r.mcap"
    mcap_io.write(sample_run(n=20), p)
    m = mapping_mod.from_dict({"channels": {"engine.speed": {"source": "engine.rpm", "unit": "rpm"}}})
    assert_input_error(p, "source signal 'engine.rpm' not in", mapping=m)


# -- property -------------------------------------------------------------------------------
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(values=st.lists(st.tuples(finite, finite, finite), min_size=2, max_size=30),
       rate=st.sampled_from([1.0, 10.0, 20.0, 50.0, 100.0, 1000.0]),
       start=st.one_of(st.none(), st.floats(0, 2e9)))
def test_random_values_round_trip_exactly(tmp_path, values, rate, start):
    arr = np.array(values)
    t = np.arange(len(arr)) / rate
    run = Run.from_arrays(t, {"battery.current": arr[:, 0], "motor.torque": arr[:, 1], "hcu.mu": arr[:, 2]},
                          meta=RunMeta(start_time=start))
    p = tmp_path / "h.mcap"
    mcap_io.write(run, p)
    raw = ingest.read_raw(p)[0]
    for j, name in enumerate(["battery.current", "motor.torque", "hcu.mu"]):
        assert np.array_equal(raw.signals[name].v, arr[:, j])
        assert np.array_equal(raw.signals[name].t, np.round(t * 1e9) / 1e9)
    back = ingest.read(p, rate=rate)
    for j, name in enumerate(["battery.current", "motor.torque", "hcu.mu"]):
        assert np.array_equal(back[name], arr[:, j])


def test_records_with_extra_trailing_bytes(tmp_path):
    """MCAP readers must skip data appended to known records (what the
    conformance suite's `pad` variants test; their binaries are not available)."""
    import struct

    run = sample_run(n=30)
    plain = tmp_path / "plain.mcap"
    mcap_io.write(run, plain, compression=None, chunked=False, summary=False)
    data = plain.read_bytes()
    out, pos = bytearray(data[:8]), 8
    while pos < len(data) - 8:
        op, ln = struct.unpack_from("<BQ", data, pos)
        body = data[pos + 9:pos + 9 + ln]
        if op != 0x05:  # a Message's data runs to the end of its record: nothing can follow it
            body += b"\x00pad\xff"
        out += struct.pack("<BQ", op, len(body)) + body
        pos += 9 + ln
    out += data[-8:]
    padded = tmp_path / "padded.mcap"
    padded.write_bytes(bytes(out))
    a, b = ingest.read_raw(plain)[0], ingest.read_raw(padded)[0]
    assert a.signals.keys() == b.signals.keys() and a.start_time == b.start_time
    for n in a.signals:
        assert np.array_equal(a.signals[n].v, b.signals[n].v) and np.array_equal(a.signals[n].t, b.signals[n].t)


def test_columnar_fast_path_equals_general_path(tmp_path, monkeypatch):
    """The all-keys-alike fast path gives exactly what the per-key path gives
    (ints, bools, floats; keys in a different order in some messages)."""
    buf = io.BytesIO()
    w = raw_writer(buf)
    ch = json_channel(w, "/bms")
    rng = np.random.default_rng(5)
    for i in range(300):
        msg = {"a": float(rng.normal()), "b": int(rng.integers(-2**62, 2**62)), "c": bool(i % 3), "d": i}
        if i % 7 == 0:
            msg = dict(reversed(list(msg.items())))
        w.add_message(ch, i * 1_000_000, json.dumps(msg).encode(), 0)
    w.finish()
    path = tmp_path / "f.mcap"
    path.write_bytes(buf.getvalue())
    taken = []
    real = mcap_io._uniform_columns
    monkeypatch.setattr(mcap_io, "_uniform_columns", lambda *a: taken.append(real(*a)) or taken[-1])
    fast = ingest.read_raw(path)[0].signals
    assert taken == [True]
    monkeypatch.setattr(mcap_io, "_uniform_columns", lambda *a: False)
    slow = ingest.read_raw(path)[0].signals
    assert fast.keys() == slow.keys() == {"bms.a", "bms.b", "bms.c", "bms.d"}
    for n in fast:
        assert np.array_equal(fast[n].v, slow[n].v) and np.array_equal(fast[n].t, slow[n].t), n
    assert np.array_equal(fast["bms.d"].v, np.arange(300))
