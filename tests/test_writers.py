"""simulate, emulate and ingest -o write through the same bulk writers, with the bytes of the reference."""

import io

import numpy as np
import pytest
from typer.testing import CliRunner

from hevval import ingest
from hevval.cli import app
from hevval.ingest import _bulkwrite, _mcap_loop
from hevval.ingest.mcap import channel_plan, run_streams, run_units

runner = CliRunner()


def _reference_mcap(run, encoding="cdr") -> bytes:
    """``ingest.mcap.write(run)`` as the mcap library's add_message loop writes it (CDR payloads by
    mcap-ros2-support's serializer)."""
    streams, prefixes = run_streams(run, encoding)
    buf = io.BytesIO()
    md = {"hevval": {"source": run.meta.source or "", "sha256": run.meta.sha256 or "",
                     "start_time_known": "false" if run.meta.start_time is None else "true"}}
    base = 0 if run.meta.start_time is None else int(round(run.meta.start_time * 1e9))
    _mcap_loop.write_mcap(buf, streams, *channel_plan(streams, encoding, run_units(run), prefixes), base, metadata=md)
    return buf.getvalue()


def _count_bulk_calls(monkeypatch):
    calls = []
    real = _bulkwrite.write_mcap
    monkeypatch.setattr(_bulkwrite, "write_mcap", lambda *a, **k: (calls.append(1), real(*a, **k))[1])
    return calls


def test_simulate_summary_without_output_prints_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(ingest, "write", lambda *a, **k: (_ for _ in ()).throw(AssertionError("wrote")))
    res = runner.invoke(app, ["simulate", "--cycle", "ece15", "--rate", "10", "--summary"])
    assert res.exit_code == 0, res.output
    assert "L/100 km" in res.output and "wrote" not in res.output
    assert list(tmp_path.iterdir()) == []


def test_simulate_without_output_or_summary_is_a_usage_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["simulate", "--cycle", "ece15"])
    assert res.exit_code == 2, res.output
    lines = [x for x in res.output.strip().splitlines() if x.strip()]
    assert len(lines) == 1 and "nothing to do" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_simulate_mcap_equals_the_mcap_librarys_loop_and_csv_reads_back(tmp_path, monkeypatch):
    from hevval.sim.simulate import simulate

    calls = _count_bulk_calls(monkeypatch)
    res = runner.invoke(app, ["simulate", "--cycle", "ece15", "--rate", "100", "-o", str(tmp_path / "s.mcap")])
    assert res.exit_code == 0, res.output
    assert calls == [1]
    run = simulate("ece15", rate=100.0).run  # deterministic: the same run again
    assert (tmp_path / "s.mcap").read_bytes() == _reference_mcap(run)
    res = runner.invoke(app, ["simulate", "--cycle", "ece15", "--rate", "100", "-o", str(tmp_path / "s.csv")])
    assert res.exit_code == 0, res.output
    back = ingest.read(tmp_path / "s.csv", rate=100.0)
    for name in run.names:
        assert np.array_equal(back[name], run[name]), name


@pytest.mark.parametrize("encoding", ["cdr", "json"])
def test_emulate_writes_the_bytes_of_the_librarys_loop(tmp_path, monkeypatch, encoding):
    from hevval.core.channels import unit_of
    from hevval.emulate.bench import emulate
    from hevval.emulate.writers import stream_topics, write

    log = emulate("ece15", seed=3)
    calls = _count_bulk_calls(monkeypatch)
    write(log, tmp_path / "b.mcap", mcap_encoding=encoding)
    assert calls == [1]
    topics, prefixes = stream_topics(log, encoding)
    streams = [(topic, ms.stamps, {ch.partition(".")[2]: v for ch, v in ms.values.items()})
               for topic, ms in zip(topics, log.streams)]
    units = {ch: unit_of(ch) for ms in log.streams for ch in ms.values if unit_of(ch)}
    buf = io.BytesIO()
    _mcap_loop.write_mcap(buf, streams, *channel_plan(streams, encoding, units, prefixes),
                          int(round(log.start_time * 1e9)), metadata={"hevval.emulate": log.metadata()})
    assert (tmp_path / "b.mcap").read_bytes() == buf.getvalue()
    # the emulated log reads back the same in either encoding: every stream's samples, at its stamps
    raw = ingest.read_raw(tmp_path / "b.mcap")[0]
    for ms in log.streams:
        for ch, v in ms.values.items():
            want = v if encoding == "cdr" else v[np.isfinite(v)]  # JSON null: no sample
            assert np.array_equal(raw.signals[ch].v, want, equal_nan=True), ch
    assert raw.extra["units"]["engine.speed"] == "rad/s"


def test_ingest_output_uses_the_same_writers(tmp_path, monkeypatch):
    from conftest import SAMPLE_CSV

    calls = _count_bulk_calls(monkeypatch)
    res = runner.invoke(app, ["ingest", str(SAMPLE_CSV), "-o", str(tmp_path / "r.mcap")])
    assert res.exit_code == 0, res.output
    assert calls == [1]
    run = ingest.read(SAMPLE_CSV)
    assert (tmp_path / "r.mcap").read_bytes() == _reference_mcap(run)
    res = runner.invoke(app, ["ingest", str(SAMPLE_CSV), "-o", str(tmp_path / "r.csv")])
    assert res.exit_code == 0, res.output
    back = ingest.read(tmp_path / "r.csv")
    for name in run.names:
        assert np.array_equal(back[name], run[name]), name
