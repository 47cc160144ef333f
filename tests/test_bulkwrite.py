"""The bulk writers against independent references: the mcap library's own ``Writer.add_message``
loop and reader, pandas' ``to_csv``, pyarrow's ``pa.table``."""

import io
import itertools
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from hevval.ingest import _bulkwrite, _csvwrite, _mcap_loop
from hevval.ingest.mcap import channel_plan
from hevval.core.run import Run

#: values orjson and repr spell differently, the extremes of float64, and what JSON cannot hold
NASTY = np.array([0.0, -0.0, 1e-5, -3.2e-7, 9.99e-5, 1e-4, 5e-324, 2.2250738585072014e-308, 1e16, -1.5e300,
                  1.7976931348623157e308, 0.1, 1 / 3, 123456789012345.6, np.nan, np.inf, -np.inf])


def _streams(n=3000, seed=0, encoding="json"):
    """Streams as the emulator makes them: two on ``/engine`` at different rates (JSON; in CDR, whose
    records have one layout per topic, the second is ``/engine/fuel``), NaN and the nasty values in
    the data, a field name JSON must escape (and ROS 2 does not allow: that topic stays JSON in a
    CDR file), a topic with no field at all."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 100.0
    speed = rng.normal(0, 100, n)
    speed[:: 97] = np.nan
    torque = np.round(rng.normal(0, 300, n), 1)
    torque[: NASTY.size] = NASTY
    odd = rng.normal(0, 1, n) * 10.0 ** rng.integers(-12, 12, n)
    return [
        ("/engine", t, {"speed": speed, "torque": torque}),
        ("/battery", t + 0.004, {"current": rng.normal(0, 50, n), 'we"ird\\name': odd, "ctl\x01\x02µ": -odd}),
        ("/engine" if encoding == "json" else "/engine/fuel", np.arange(n // 5) / 20.0 + 0.001,
         {"fuel_rate": rng.random(n // 5)}),
        ("/marker", t[::50], {}),
    ]


def _both(streams, encoding="json", **opts):
    plan = channel_plan(streams, encoding, prefixes={"/engine/fuel": "engine"})
    base = 1_700_000_000_123_456_789
    md = {"hevval": {"source": "x.mcap", "n": 3}}
    ref, bulk = io.BytesIO(), io.BytesIO()
    _mcap_loop.write_mcap(ref, streams, *plan, base, metadata=md, **opts)
    _bulkwrite.write_mcap(bulk, streams, *plan, base, metadata=md, **opts)
    return ref.getvalue(), bulk.getvalue()


OPTIONS = [dict(encoding=e, compression=c, chunked=ch, summary=s, message_index=m)
           for e, c, ch, s, m in itertools.product(["cdr", "json"], ["zstd", "lz4", None], [True, False],
                                                   [True, False], [True, False])]


@pytest.mark.parametrize("opts", OPTIONS, ids=lambda o: "-".join(f"{k}={v}" for k, v in o.items()))
def test_mcap_bytes_equal_the_mcap_librarys_writer_for_every_option(opts, monkeypatch):
    # small chunks, windows and blocks, so that every boundary is crossed many times and falls
    # at different places: chunks of 8 KiB (~90 chunks), windows of 700 messages, blocks of 37 rows
    monkeypatch.setattr(_bulkwrite, "WINDOW", 700)
    monkeypatch.setattr(_bulkwrite, "BLOCK", 37)
    ref, bulk = _both(_streams(encoding=opts["encoding"]), chunk_size=8192, **opts)
    assert bulk == ref


def test_streams_wider_than_the_marker_bytes_stay_identical(monkeypatch):
    # a 40-field topic (past the 31 marker bytes: its numbers are split one by one), and with the
    # markers limited to one, every stream of more than two fields takes that path
    rng = np.random.default_rng(7)
    t = np.arange(2000) * 0.01
    wide = [("/wide", t, {f"f{j}": rng.normal(size=t.size) * 10.0 ** (j - 20) for j in range(40)})]
    ref, bulk = _both(wide + _streams(n=2000), chunk_size=30_000)
    assert bulk == ref
    monkeypatch.setattr(_bulkwrite, "MARKERS", 1)
    ref, bulk = _both(_streams(n=2000), chunk_size=30_000)
    assert bulk == ref


def test_mcap_bytes_equal_at_the_default_chunk_size_over_several_chunks():
    ref, bulk = _both(_streams(n=40_000, seed=1))
    from mcap.reader import make_reader

    assert make_reader(io.BytesIO(bulk)).get_summary().statistics.chunk_count >= 3
    assert bulk == ref


def test_streams_on_one_time_base_take_the_in_place_path_and_stay_identical(monkeypatch):
    # the run writer's case (every topic at the run's stamps): records placed by slice assignment
    rng = np.random.default_rng(4)
    t = np.arange(5000) * 0.01
    streams = [(f"/t{k}", t, {f"f{j}": rng.normal(size=t.size) for j in range(k + 1)}) for k in range(4)]
    called = []
    monkeypatch.setattr(_bulkwrite, "_objects", lambda items: called.append(1))  # the scatter path
    ref, bulk = _both(streams, chunk_size=20_000)
    assert bulk == ref and not called


def test_cdr_streams_on_one_time_base_take_the_uniform_path_and_stay_identical(monkeypatch):
    # every stream its own CDR channel at the same stamps: records built row by row, no sort
    rng = np.random.default_rng(5)
    t = np.arange(7000) * 0.01
    streams = [(f"/t{k}", t, {f"f{j}": rng.normal(size=t.size) for j in range(k + 1)}) for k in range(4)]
    streams[2][2]["f1"][::7] = np.nan
    monkeypatch.setattr(_bulkwrite, "WINDOW", 1000)
    orders = []
    real = _bulkwrite._Order
    monkeypatch.setattr(_bulkwrite, "_Order", lambda *a: orders.append(1) or real(*a))
    for chunked, summary in itertools.product([True, False], [True, False]):
        ref, bulk = _both(streams, "cdr", chunk_size=20_000, chunked=chunked, summary=summary)
        assert bulk == ref
    assert not orders  # the sorted order was never built
    # unsorted stamps, or one stream on other stamps, take the general path and stay identical
    shuffled = [(tp, t[::-1].copy(), cols) for tp, _t, cols in streams]
    other = streams[:3] + [("/t3", t + 0.003, streams[3][2])]
    for case in (shuffled, other):
        ref, bulk = _both(case, "cdr", chunk_size=20_000)
        assert bulk == ref
    assert len(orders) == 2


def test_cdr_payloads_decode_with_mcap_ros2_through_the_mcap_librarys_reader():
    # the `mcap` Python reader with the ROS 2 decoder (what rosbag2 users have) reads every value back
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    streams = _streams(n=3000, seed=8, encoding="cdr")
    plan, chans = channel_plan(streams, "cdr", prefixes={"/engine/fuel": "engine"})
    buf = io.BytesIO()
    _bulkwrite.write_mcap(buf, streams, plan, chans, 7_000_000_000, chunk_size=16_384)
    reader = make_reader(io.BytesIO(buf.getvalue()), decoder_factories=[DecoderFactory()], validate_crcs=True)
    encodings = {c.topic: c.message_encoding for c in reader.get_summary().channels.values()}
    got: dict = {}
    for _schema, channel, _msg, decoded in reader.iter_decoded_messages(topics=["/engine", "/engine/fuel"],
                                                                       log_time_order=False):
        got.setdefault(channel.topic, []).append(decoded)
    assert encodings == {"/engine": "cdr", "/engine/fuel": "cdr", "/battery": "json", "/marker": "json"}
    for topic, _stamps, cols in streams:
        if encodings[topic] != "cdr":
            continue
        for f, v in cols.items():
            back = np.array([getattr(m, f) for m in got[topic]])
            assert back.view(np.uint64).tolist() == np.asarray(v, float).view(np.uint64).tolist(), (topic, f)


def _decoded(data: bytes):
    from mcap.reader import make_reader

    out = {}
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    for _schema, channel, msg in reader.iter_messages(log_time_order=False):
        out.setdefault(channel.topic, []).append((msg.log_time, json.loads(msg.data)))
    return out


@pytest.mark.parametrize("compression", ["zstd", "lz4", None])
def test_values_round_trip_bit_for_bit_through_the_mcap_librarys_reader(compression):
    streams = _streams(n=4000, seed=2)
    plan, chans = channel_plan(streams, "json")
    topics = [c.topic for c in plan]
    buf = io.BytesIO()
    _bulkwrite.write_mcap(buf, streams, plan, chans, 5_000_000_000, compression=compression,
                          chunk_size=16_384)
    got = _decoded(buf.getvalue())
    for topic in topics:
        parts = [(s, c) for tp, s, c in streams if tp == topic]
        expect = sorted(((5_000_000_000 + int(round(x * 1e9)), k, i) for k, (s, _c) in enumerate(parts)
                         for i, x in enumerate(s)))
        assert [t for t, _ in got[topic]] == [t for t, _k, _i in expect]
        for (_t, obj), (_t2, k, i) in zip(got[topic], expect):
            cols = parts[k][1]
            assert list(obj) == list(cols)
            for f, v in obj.items():
                x = float(cols[f][i])
                if math.isfinite(x):
                    assert np.float64(v).view(np.uint64) == np.float64(x).view(np.uint64), (f, v, x)
                else:
                    assert v is None  # NaN and infinities are JSON null: no sample


def test_a_run_written_as_mcap_reads_back_unchanged(tmp_path):
    from hevval import ingest
    rng = np.random.default_rng(3)
    n = 30_000  # several 1 MiB chunks
    t = np.arange(n) / 100.0
    run = Run.from_arrays(t, {"battery.current": rng.normal(0, 80, n), "battery.voltage": 600 + rng.normal(0, 5, n),
                              "engine.speed": np.abs(rng.normal(150, 40, n)),
                              "vehicle.brake_torque": rng.normal(0, 1e-6, n)})
    for comp, enc in itertools.product(("zstd", "lz4", None), ("cdr", "json")):
        ingest.mcap.write(run, tmp_path / "r.mcap", compression=comp, encoding=enc)
        back = ingest.read(tmp_path / "r.mcap", rate=100.0)
        assert back.names == run.names and len(back) == n
        for name in run.names:
            assert np.array_equal(back[name], run[name]), (comp, enc, name)


@pytest.mark.parametrize("encoding", ["cdr", "json"])
def test_no_messages_gives_the_librarys_file(encoding):
    ref, bulk = _both([("/engine", np.empty(0), {"speed": np.empty(0)})], encoding)
    assert bulk == ref


@pytest.mark.parametrize("encoding", ["cdr", "json"])
def test_negative_log_times_are_refused(encoding):
    streams = [("/engine", np.array([-1.0, 0.0]), {"speed": np.array([1.0, 2.0])})]
    with pytest.raises(ValueError, match=">= 0"):
        _bulkwrite.write_mcap(io.BytesIO(), streams, *channel_plan(streams, encoding), 0)


def test_cdr_streams_sharing_a_topic_must_share_its_fields():
    streams = [("/engine", np.arange(3.0), {"speed": np.ones(3)}), ("/engine", np.arange(2.0), {"torque": np.ones(2)})]
    with pytest.raises(ValueError, match="own topics"):
        channel_plan(streams, "cdr")


# -- atomic output ---------------------------------------------------------------------

def test_a_writer_failing_midway_leaves_no_output_and_no_temporary(tmp_path, monkeypatch):
    from hevval.ingest import mcap

    calls = []

    def failing(data, compression):
        calls.append(1)
        if len(calls) == 3:
            raise OSError("disk on fire")
        return _bulkwrite.__dict__["_real_compress"](data, compression)

    monkeypatch.setitem(_bulkwrite.__dict__, "_real_compress", _bulkwrite._compress)
    monkeypatch.setattr(_bulkwrite, "_compress", failing)
    out = tmp_path / "r.mcap"
    out.write_bytes(b"old contents")
    with pytest.raises(OSError, match="disk on fire"):
        mcap.write_streams(out, _streams(n=40_000, encoding="cdr"), compression="zstd")
    assert len(calls) >= 3
    assert out.read_bytes() == b"old contents"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.mcap"]


@pytest.mark.skipif(sys.platform == "win32", reason="SIGKILL")
@pytest.mark.parametrize("suffix", [".mcap", ".csv"])
def test_a_killed_writer_leaves_the_old_output_untouched(tmp_path, suffix):
    out = tmp_path / f"r{suffix}"
    out.write_bytes(b"old contents")
    code = textwrap.dedent(f"""
        import numpy as np
        from hevval import ingest
        from hevval.core.run import Run
        n = 3_000_000
        t = np.arange(n) / 100.0
        run = Run.from_arrays(t, {{f"battery.c{{k}}": np.sin(t + k) for k in range(8)}})
        print("writing", flush=True)
        ingest.write(run, {str(out)!r})
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "writing"
    deadline = time.monotonic() + 60
    tmp = []
    while time.monotonic() < deadline and not tmp:  # kill it once the temporary file is being written
        tmp = [q for q in tmp_path.iterdir() if q.name.startswith(f".{out.name}.") and q.stat().st_size > 0]
        time.sleep(0.01)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert tmp, "the writer never started its temporary file"
    assert out.read_bytes() == b"old contents"


# -- CSV -----------------------------------------------------------------------------------

def _frame_csv(names, cols) -> bytes:
    import pandas as pd

    buf = io.StringIO()
    pd.DataFrame(dict(zip(names, cols))).to_csv(buf, index=False, float_format=None)
    return buf.getvalue().encode()


@pytest.mark.parametrize("n", [0, 1, 5000, 9000])
def test_csv_bytes_equal_pandas_to_csv(n):
    rng = np.random.default_rng(n)
    cols = [np.arange(n) / 20.0, rng.normal(0, 1, n) * 10.0 ** rng.integers(-12, 18, n),
            np.round(rng.normal(0, 100, n), 2), rng.normal(0, 1e-6, n)]
    if n:
        cols[1][: min(n, NASTY.size)] = NASTY[: min(n, NASTY.size)]
        cols[2][:: 7] = np.nan
    names = ["t", "engine.speed", 'odd,"name"', "vehicle.brake_torque"]
    buf = io.BytesIO()
    _csvwrite.write_csv(buf, names, cols)
    assert buf.getvalue() == _frame_csv(names, cols)


def test_csv_values_read_back_bit_for_bit(tmp_path):
    from hevval import ingest
    rng = np.random.default_rng(5)
    n = 6000
    t = np.arange(n) / 20.0
    run = Run.from_arrays(t, {"battery.current": rng.normal(0, 80, n), "vehicle.brake_torque": rng.normal(0, 1e-7, n),
                              "engine.speed": rng.normal(0, 1, n) * 10.0 ** rng.integers(-10, 10, n)})
    ingest.write(run, tmp_path / "r.csv")
    back = ingest.read(tmp_path / "r.csv", rate=20.0)
    for name in run.names:
        assert np.array_equal(back[name], run[name]), name


# -- Parquet ---------------------------------------------------------------------------

def test_parquet_equals_pyarrows_table_and_does_not_import_pandas(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from hevval.ingest import parquet

    rng = np.random.default_rng(6)
    n = 1000
    data = {"battery.current": rng.normal(0, 80, n), "engine.speed": rng.normal(0, 1, n)}
    data["engine.speed"][::9] = np.nan
    run = Run.from_arrays(np.arange(n) / 20.0, data)
    parquet.write(run, tmp_path / "a.parquet")
    # pyarrow's own table with each field's unit in its metadata, as hevval writes it
    ref = pa.table({"t": run.t, **{k: run[k] for k in run.names}})
    units = {"t": "s", "battery.current": "A", "engine.speed": "rad/s"}
    ref = ref.cast(pa.schema([f.with_metadata({b"unit": units[f.name].encode()}) for f in ref.schema]))
    pq.write_table(ref, tmp_path / "b.parquet")
    assert (tmp_path / "a.parquet").read_bytes() == (tmp_path / "b.parquet").read_bytes()

    code = textwrap.dedent(f"""
        import sys, numpy as np
        from hevval.ingest import parquet
        from hevval.core.run import Run
        parquet.write(Run.from_arrays(np.arange(10.0), {{"engine.speed": np.ones(10)}}), {str(tmp_path / "c.parquet")!r})
        print("pandas" in sys.modules)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    assert os.path.getsize(tmp_path / "c.parquet") > 0
