"""Every MCAP file hevval writes opens in Foxglove: read by Foxglove's own reader (``@mcap/core``'s
indexed reader, which refuses a chunk without message indexes, with Foxglove's ROS 2 decoders) under
node, and by the ``mcap`` Python reader with the matching decoder (mcap-ros2-support), and both see
exactly what hevval reads.

The node packages are installed by ``.ci/run`` (``npm ci`` in ``tests/node``); outside CI the test is
skipped when node or the packages are missing, in CI (``CI=true``) it fails.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT

NODE_DIR = ROOT / "tests" / "node"
READER = NODE_DIR / "read_mcap.mjs"


def _node_reader():
    node = shutil.which("node")
    have = node is not None and (NODE_DIR / "node_modules" / "@mcap" / "core").is_dir()
    if not have:
        why = ("node is not installed" if node is None else
               f"@mcap/core is not installed (npm ci --prefix {NODE_DIR.relative_to(ROOT)})")
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"{why}: .ci/run must install it; this check cannot be skipped in CI")
        pytest.skip(why)
    return node


def _foxglove_read(paths) -> dict:
    node = _node_reader()
    res = subprocess.run([node, str(READER), *map(str, paths)], capture_output=True, text=True, timeout=600)
    out = {}
    for line in res.stdout.splitlines():
        d = json.loads(line)
        out[d["file"]] = d
    errors = {f: d["error"] for f, d in out.items() if "error" in d}
    assert not errors and res.returncode == 0, (errors, res.stderr[-2000:])
    return out


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """One file from every writer hevval has, through the commands users run."""
    from typer.testing import CliRunner

    from hevval.cli import app

    d = tmp_path_factory.mktemp("written")
    runner = CliRunner()
    commands = {
        "simulate.mcap": ["simulate", "--cycle", "ece15", "--rate", "20", "-o", d / "simulate.mcap"],
        "simulate_json.mcap": ["simulate", "--cycle", "ece15", "--rate", "20", "--mcap-encoding", "json",
                               "-o", d / "simulate_json.mcap"],
        "emulate.mcap": ["emulate", "--cycle", "ece15", "--seed", "3", "-o", d / "emulate.mcap"],
        "emulate_json.mcap": ["emulate", "--cycle", "ece15", "--seed", "3", "--mcap-encoding", "json",
                              "-o", d / "emulate_json.mcap"],
        "ingest.mcap": ["ingest", d / "emulate_json.mcap", "-o", d / "ingest.mcap"],
        "traces.mcap": ["validate", d / "emulate.mcap", "-q", "--traces", d / "traces.mcap",
                        "--foxglove-layout", d / "layout.json"],
    }
    for name, args in commands.items():
        res = runner.invoke(app, [str(a) for a in args])
        assert res.exit_code in (0, 1) and (d / name).exists(), (name, res.output)
    # the library's other options: each compression
    from hevval import ingest
    from hevval.ingest import mcap

    run = ingest.read(d / "ingest.mcap")
    for comp in ("lz4", None):
        mcap.write(run, d / f"ingest_{comp}.mcap", compression=comp)
    return sorted(d.glob("*.mcap"))


def _names(path: Path) -> dict[str, str]:
    """topic -> the prefix hevval names its fields with (channel metadata hevval.prefix, else the topic)."""
    from hevval.ingest._mcap_records import scan

    return {c.topic: c.metadata.get("hevval.prefix", c.topic.lstrip("/")) for c in scan(path).channels.values()}


@pytest.fixture(scope="module")
def seen(written):
    return _foxglove_read(written)


def test_foxglove_reads_every_file_hevval_writes_as_hevval_does(written, seen):
    from hevval import ingest

    assert sorted(seen) == sorted(map(str, written))
    for path in written:
        raw = ingest.read_raw(path)[0]
        prefixes = _names(path)
        got = {}
        for topic, t in seen[str(path)]["topics"].items():
            pre = prefixes[topic]
            for leaf, f in t["fields"].items():
                got[f"{pre}.{leaf}" if pre else leaf] = f
        assert sorted(got) == sorted(raw.signals), path.name
        for name, f in got.items():
            v = raw.signals[name].v
            finite = v[np.isfinite(v)]
            assert f["count"] == v.size, (path.name, name)
            assert f["first"] == [("NaN" if math.isnan(x) else x) for x in v[:5].tolist()], (path.name, name)
            assert f["sum"] == pytest.approx(float(np.sum(finite)), rel=1e-12, abs=1e-9), (path.name, name)


def test_foxglove_sees_the_topics_and_schemas_named_in_docs(seen):
    by = {Path(k).name: v["topics"] for k, v in seen.items()}
    assert set(by["simulate.mcap"]) == {"/run"} and by["simulate.mcap"]["/run"]["schema"] == "hevval_msgs/msg/Run"
    assert "battery.voltage" in by["simulate.mcap"]["/run"]["fields"]
    assert {"/engine/eec", "/engine/fuel", "/motor"} <= set(by["emulate.mcap"])
    assert all(t["encoding"] == "cdr" for t in by["emulate.mcap"].values())
    # the traces: a topic per check, on the check's own time axis (each check runs on its own window)
    assert {"experiment", "simulation"} <= set(by["traces.mcap"]["/checks/battery_voltage"]["fields"])


def test_a_file_without_message_indexes_is_what_foxglove_refuses(tmp_path):
    # the reader under test can fail: the same run without message indexes (as emulate wrote them
    # before) is refused with the error users saw
    from hevval.ingest import mcap

    streams = [("/engine", np.arange(100) * 0.01, {"speed": np.arange(100.0)})]
    mcap.write_streams(tmp_path / "noindex.mcap", streams, message_index=False)
    node = _node_reader()
    res = subprocess.run([node, str(READER), str(tmp_path / "noindex.mcap")], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 1 and "message indexes" in json.loads(res.stdout)["error"]


def test_the_mcap_python_reader_with_the_ros2_decoder_reads_every_file(written):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from hevval import ingest

    for path in written:
        raw = ingest.read_raw(path)[0]
        prefixes = _names(path)
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            assert all(ix.message_index_offsets for ix in summary.chunk_indexes), path.name
            cdr = [c.topic for c in summary.channels.values() if c.message_encoding == "cdr"]
            values: dict = {}
            for _s, channel, _m, msg in reader.iter_decoded_messages(topics=cdr, log_time_order=False):
                pre = prefixes[channel.topic]
                stack = [(pre, msg)]
                while stack:
                    p, m = stack.pop()
                    for k in m.__slots__:
                        x = getattr(m, k)
                        name = f"{p}.{k}" if p else k
                        if isinstance(x, float):
                            values.setdefault(name, []).append(x)
                        else:
                            stack.append((name, x))
        for name, vals in values.items():
            assert np.array_equal(np.array(vals), raw.signals[name].v, equal_nan=True), (path.name, name)
        if cdr:
            assert values, path.name


def test_the_foxglove_layout_plots_what_the_traces_hold(written, seen):
    # every path of every plot is a topic and field Foxglove's reader decoded from the traces file,
    # two per check that ran (measured, simulated), titled with the check's unit
    traces = next(p for p in written if p.name == "traces.mcap")
    layout = json.loads((traces.parent / "layout.json").read_text())
    fields = {f"{topic}.{leaf}" for topic, t in seen[str(traces)]["topics"].items() for leaf in t["fields"]}
    plots = {k: v for k, v in layout["configById"].items() if k.startswith("Plot!")}
    assert plots
    paths = [p["value"] for v in plots.values() for p in v["paths"]]
    assert set(paths) == fields  # every series plotted, nothing plotted that is not there
    for v in plots.values():
        assert [p["label"] for p in v["paths"]] == ["measured", "simulated"] and v["title"].endswith(
            ": measured vs simulated") and "[" in v["title"]

    def ids(node):
        return [node] if isinstance(node, str) else ids(node["first"]) + ids(node["second"])

    assert sorted(ids(layout["layout"])) == sorted(layout["configById"])  # the mosaic shows every panel once
