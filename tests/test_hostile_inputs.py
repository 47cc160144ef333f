"""Hostile and broken files from other labs (issue 10, the readers' rows of its table).

Every row is a case: the crafted file is generated here (never committed),
``hevval`` runs on it through its real entry point, and the test asserts the
exit code, a single error line (no traceback) and bounds on time and memory.

How it is measured: all cases run in one child process
(``tests/_hostile_worker.py``), each after a warm-up command of the same
format so that imports are not counted; the child resets its peak resident
size (``/proc/self/clear_refs``) before each case and reports the peak above
the resident size before it.  The memory bound is the issue's 256 MB.  The
time bound is the issue's 1 s scaled by how overloaded the machine is (load
average per core, at least 1, at most 10): several test sessions share this
2-core machine, and a fixed 1 s failed even for instant refusals there.
"""

from __future__ import annotations

import gzip
import io
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
WORKER = Path(__file__).with_name("_hostile_worker.py")
MIB = 1 << 20
MEMORY_BOUND_MIB = 256


def time_bound(seconds: float = 1.0) -> float:
    load = os.getloadavg()[0] / (os.cpu_count() or 1)
    return seconds * min(10.0, max(1.0, load))


# -- MCAP by hand (so that any field can lie) ----------------------------------------------
MAGIC = b"\x89MCAP0\r\n"


def _rec(op: int, body: bytes) -> bytes:
    return bytes([op]) + struct.pack("<Q", len(body)) + body


def _s(x: bytes | str) -> bytes:
    x = x.encode() if isinstance(x, str) else x
    return struct.pack("<I", len(x)) + x


def channel(cid: int, topic: bytes | str) -> bytes:
    return _rec(4, struct.pack("<HH", cid, 0) + _s(topic) + _s("json") + struct.pack("<I", 0))


def message(cid: int, t_ns: int, payload: bytes, seq: int = 0) -> bytes:
    return _rec(5, struct.pack("<HIQQ", cid, seq, t_ns, t_ns) + payload)


def chunk(records_compressed: bytes, declared: int, compression: str) -> bytes:
    return _rec(6, struct.pack("<QQQI", 0, 0, declared, 0) + _s(compression)
                + struct.pack("<Q", len(records_compressed)) + records_compressed)


def mcap(*records: bytes) -> bytes:
    return (MAGIC + _rec(1, _s("") + _s("hostile-test")) + b"".join(records)
            + _rec(2, struct.pack("<QQI", 0, 0, 0)) + MAGIC)


def zeros_compressed(kind: str, size: int) -> bytes:
    """``size`` zero bytes compressed by ``kind``, built a MiB at a time."""
    block = bytes(MIB)
    n = size // MIB
    if kind == "zstd":
        import zstandard

        c = zstandard.ZstdCompressor(level=1).compressobj()
        return b"".join(c.compress(block) for _ in range(n)) + c.flush()
    if kind == "lz4":
        import lz4.frame

        c = lz4.frame.LZ4FrameCompressor()
        return c.begin() + b"".join(c.compress(block) for _ in range(n)) + c.flush()
    c = zlib.compressobj(1)
    return b"".join(c.compress(block) for _ in range(n)) + c.flush()


def gz(path: Path, block: bytes, repeat: int) -> Path:
    with gzip.GzipFile(path, "wb", compresslevel=1, mtime=0) as g:
        for _ in range(repeat):
            g.write(block)
    return path


# -- the other formats -----------------------------------------------------------------------
DBC_HEAD = 'VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_: X\n\n'


def dbc(signals: str, nbytes: int = 8) -> str:
    return DBC_HEAD + f"BO_ 291 M: {nbytes} X\n" + signals + "\n"


def native_csv(path: Path, n: int = 400, extra: dict | None = None) -> Path:
    """A small native-layout run at 20 Hz with the battery channels (three checks run)."""
    t = np.arange(n) / 20.0
    cur = 50 * np.sin(t / 3)
    soc = 0.6 - np.cumsum(cur) / 20 / (3600 * 60)
    cols = {"t": t, "battery.current": cur, "battery.voltage": 600 + 80 * (soc - 0.5) - 0.1 * cur,
            "battery.soc": soc, "motor.speed": np.abs(100 * np.sin(t / 5)), "motor.torque": 300 * np.sin(t / 4),
            **(extra or {})}
    lines = [",".join(cols)] + [",".join(repr(float(c[i])) for c in cols.values()) for i in range(n)]
    path.write_text("\n".join(lines) + "\n")
    return path


def vehicle_copy(tmp: Path, name: str, edits: dict[str, str]) -> Path:
    """The reference bus in ``tmp/name`` with ``key = value`` lines of vehicle.toml replaced."""
    d = tmp / name
    shutil.copytree(ROOT / "datasets" / "vehicles" / "reference_bus", d)
    text = (d / "vehicle.toml").read_text()
    for key, value in edits.items():
        lines = text.splitlines()
        hits = [i for i, ln in enumerate(lines) if ln.split("=")[0].strip() == key]
        assert hits, key
        lines[hits[0]] = f"{key} = {value}"
        text = "\n".join(lines) + "\n"
    (d / "vehicle.toml").write_text(text)
    return d


# -- the cases ---------------------------------------------------------------------------------
def build_cases(d: Path) -> list[dict]:
    """Every case: id, args, env, warm-up, expected exit code, text the error line holds, time bound."""
    cases = []

    def case(id_, args, expect, code=2, env=None, warm=None, seconds=1.0, stream="stderr"):
        cases.append({"id": id_, "args": [str(a) for a in args], "env": env or {}, "expect": expect, "exit": code,
                      "warm": [[str(a) for a in w] for w in (warm or [])], "seconds": seconds, "stream": stream})

    missing = d / "missing.csv"
    case("baseline_missing_file", ["validate", missing], "no such file")

    # MCAP chunks: zstd / lz4 bombs with a correct and with a lying size field
    ch = channel(1, "/battery")
    warm_mcap = d / "warm.mcap"
    warm_mcap.write_bytes(mcap(ch, message(1, 0, b'{"voltage": 1}')))
    wm = [["validate", warm_mcap]]
    z1g = zeros_compressed("zstd", 1 << 30)
    (d / "zstd_true.mcap").write_bytes(mcap(ch, chunk(z1g, 1 << 30, "zstd")))
    case("mcap_zstd_chunk_1GiB_correct_size", ["validate", d / "zstd_true.mcap"], "over the limit", warm=wm)
    (d / "zstd_lying.mcap").write_bytes(mcap(ch, chunk(z1g, 1024, "zstd")))
    case("mcap_zstd_chunk_lying_size", ["validate", d / "zstd_lying.mcap"], "header says 1024", warm=wm)
    l300 = zeros_compressed("lz4", 300 * MIB)
    (d / "lz4_true.mcap").write_bytes(mcap(ch, chunk(l300, 300 * MIB, "lz4")))
    case("mcap_lz4_chunk_300MiB_correct_size", ["validate", d / "lz4_true.mcap"], "over the limit", warm=wm)
    (d / "lz4_lying.mcap").write_bytes(mcap(ch, chunk(l300, 1024, "lz4")))
    case("mcap_lz4_chunk_lying_size", ["validate", d / "lz4_lying.mcap"], "header says 1024", warm=wm)
    # 200 MB of zeros inside the caps: inflated, then refused at the first record (not 22 M empty records)
    (d / "zstd_200MB.mcap").write_bytes(mcap(ch, chunk(zeros_compressed("zstd", 200 * MIB), 200 * MIB, "zstd")))
    case("mcap_200MB_zstd_bomb", ["validate", d / "zstd_200MB.mcap"], "opcode 0x00", warm=wm, seconds=2.0)

    # time stamps spanning 10^7 s (two samples)
    two = b'{"voltage": 600.0, "current": 1.0}'
    (d / "span.mcap").write_bytes(mcap(ch, message(1, 0, two), message(1, 10**16, two, 1)))
    case("mcap_stamps_span_1e7_s", ["validate", d / "span.mcap"], "over the cap of 1e+08 samples", warm=wm)
    (d / "span.csv").write_text("t,battery.voltage,battery.current\n0,600,1\n1e7,600,1\n")
    case("csv_stamps_span_1e7_s", ["validate", d / "span.csv"], "over the cap of 1e+08 samples",
         warm=[["validate", missing]])

    # rates
    good = native_csv(d / "good.csv")
    for rate in ("1e9", "inf", "nan", "0", "-5"):
        case(f"rate_{rate}", ["validate", good, "--rate", rate], "resampling rate", warm=[["validate", missing]])
    for name, value, expect in (("tiny", "1e-300", "over the cap"), ("infinite", "inf", "rate_hz: expected a finite")):
        m = d / f"rate_{name}.toml"
        m.write_text(f'[time]\nrate_hz = {value}\n[channels]\n"battery.voltage" = "v"\n"battery.current" = "i"\n')
        (d / "rate_log.csv").write_text("v,i\n600,1\n601,2\n602,3\n")
        case(f"mapping_rate_hz_{name}", ["validate", d / "rate_log.csv", "--mapping", m], expect,
             warm=[["validate", missing]])
    bench = ROOT / "datasets" / "bench" / "ctcbc_bench.mcap"
    case("rate_5000_on_the_1313_s_sample", ["validate", bench, "--rate", "5000"], "over the cap",
         warm=[["validate", warm_mcap]], seconds=3.0)

    # TOML values
    (d / "log.csv").write_text("t,v\n0,600\n0.05,601\n0.1,602\n")
    for name, body, expect in (
        ("scale_abc", '[channels]\n"battery.voltage" = { source = "v", scale = "abc" }\n',
         'channels."battery.voltage".scale: expected a finite number, got \'abc\''),
        ("negative_density", '[channels]\n"engine.fuel_rate" = { source = "v", unit = "L/h", density = -832 }\n',
         'channels."engine.fuel_rate".density: expected a finite number in (0, 100000], got -832'),
        ("nested_10000_deep", "a = " + "[" * 10_000 + "]" * 10_000 + "\n", "nests tables or arrays more than 32"),
    ):
        m = d / f"{name}.toml"
        m.write_text(body)
        case(f"mapping_{name}", ["validate", d / "log.csv", "--mapping", m], expect, warm=[["validate", missing]])

    # DBC layouts
    frames = d / "frames.log"
    frames.write_text("(0.000000) can0 123#0102030405060708\n(0.050000) can0 123#0102030405060708\n")
    ok_dbc = d / "ok.dbc"
    ok_dbc.write_text(dbc(' SG_ S : 0|8@1+ (1,0) [0|0] "" X\n'))
    wc = [["validate", frames, "--dbc", ok_dbc]]
    for name, sig, expect in (
        ("signal_65_bits", ' SG_ S : 0|65@1+ (1,0) [0|0] "" X\n', "S: 65 bits wide"),
        ("signal_100_bits", ' SG_ S : 0|100@1+ (1,0) [0|0] "" X\n', "S: 100 bits wide"),
        ("far_start_bit", ' SG_ S : 4000000|8@1+ (1,0) [0|0] "" X\n', "S: ends at bit 4000007, beyond the message's 8 bytes"),
        ("signal_beyond_frame", ' SG_ S : 60|8@1+ (1,0) [0|0] "" X\n', "S: ends at bit 67, beyond the message's 8 bytes"),
        ("overlapping_signals", ' SG_ A : 0|16@1+ (1,0) [0|0] "" X\n SG_ B : 8|16@1+ (1,0) [0|0] "" X\n',
         "overlaps signal 'A'"),
    ):
        p = d / f"{name}.dbc"
        p.write_text(dbc(sig))
        case(f"dbc_{name}", ["validate", frames, "--dbc", p], expect, warm=wc)

    # text logs
    blank = d / "blank.log"
    blank.write_bytes(b"\n" * (80 * MIB))
    case("candump_80MB_of_newlines", ["validate", blank, "--dbc", ok_dbc], "no CAN data frames", warm=wc,
         seconds=2.0)
    long_line = d / "long_line.csv"
    with open(long_line, "wb") as f:
        f.write(b"t,battery.current\n0,")
        f.write(b"1" * (100 * MIB))
        f.write(b"\n")
    case("csv_one_100MB_line", ["validate", long_line], "line 2 (at least): 4.194e+06 bytes is over the limit",
         warm=[["validate", good, "-q"]])
    cell = d / "big_cell.csv"
    cell.write_text("t,battery.current\n0," + "x" * (20 * MIB) + "\n0.05,1\n")
    case("csv_20MB_cell_echoed_as_excerpt", ["validate", cell],
         "column 'battery.current' is not numeric (data row 1: 'xxxx", env={"HEVVAL_MAX_LINE": str(64 * MIB)},
         warm=[["validate", good, "-q"]], seconds=2.0)

    # MCAP JSON: 10^5 distinct keys; a payload straddling its message boundary; names
    many = mcap(ch, *[message(1, i * 50_000_000, b'{"k%d": 1.0}' % i, i) for i in range(100_000)])
    (d / "keys.mcap").write_bytes(many)
    case("mcap_1e5_distinct_json_keys", ["validate", d / "keys.mcap"], "more than 20000 distinct numeric fields",
         warm=wm, seconds=2.0)
    straddle = mcap(ch, message(1, 0, b'{"voltage": [1'), message(1, 50_000_000, b'2], "current": 1}, {"voltage": 5}', 1))
    (d / "straddle.mcap").write_bytes(straddle)
    case("mcap_json_payload_straddles_message_boundary", ["validate", d / "straddle.mcap"],
         "JSON payload of message 0 does not end at its message boundary", warm=wm)
    bad_utf8 = mcap(channel(1, b"/bat\xfftery"), message(1, 0, b'{"v": 1}'), message(1, 50_000_000, b'{"v": 2}', 1))
    (d / "utf8.mcap").write_bytes(bad_utf8)
    case("mcap_topic_with_invalid_utf8", ["inspect", d / "utf8.mcap"], "bat\\xfftery", code=0, warm=wm,
         stream="stdout")
    ansi = mcap(channel(1, "/x\x1b[2J\x1b[H"), message(1, 0, b'{"a\\u001b[31m": 1}'),
                message(1, 50_000_000, b'{"a\\u001b[31m": 2}', 1))
    (d / "ansi.mcap").write_bytes(ansi)
    case("ansi_escapes_in_topic_and_field_names", ["inspect", d / "ansi.mcap"], "\\x1b[2J", code=0, warm=wm,
         stream="stdout")

    # gzip inputs inflating past the cap (lowered to 64 MiB here: see docs/limits.md)
    cap64 = {"HEVVAL_MAX_INFLATED": str(64 * MIB)}
    gz(d / "bomb.csv.gz", b"0" * MIB, 160)
    case("csv_gz_inflating_past_the_cap", ["validate", d / "bomb.csv.gz"], "gzip input inflates past the cap",
         env=cap64, warm=[["validate", missing]], seconds=2.0)
    gz(d / "bomb.mcap.gz", bytes(MIB), 160)
    case("mcap_gz_inflating_past_the_cap", ["validate", d / "bomb.mcap.gz"], "gzip input inflates past the cap",
         env=cap64, warm=wm, seconds=2.0)

    # MF4 DZ block and BLF log container bombs (zlib, 300 MiB of zeros in a ~1 MB file)
    z300 = zeros_compressed("zlib", 300 * MIB)
    mf4_head = b"MDF     4.10    amdf4.10" + bytes(40)  # 64-byte identification block
    dz = struct.Struct("<4s4xQQ2sBxIQQ")
    for name, declared in (("correct_size", 300 * MIB), ("lying_size", 1024)):
        block = dz.pack(b"##DZ", dz.size + len(z300), 0, b"DT", 0, 0, declared, len(z300)) + z300
        (d / f"dz_{name}.mf4").write_bytes(mf4_head + block)
        case(f"mf4_dz_block_bomb_{name}", ["validate", d / f"dz_{name}.mf4"],
             "over the limit" if declared > 1024 else "inflates to more than the 1024 bytes it declares",
             warm=[["validate", d / "warm.mf4"]])
    (d / "warm.mf4").write_bytes(b"not an mdf file")
    blf_head = b"LOGG" + struct.pack("<L", 144) + bytes(136)
    for name, declared in (("correct_size", 300 * MIB), ("lying_size", 1024)):
        obj = (struct.pack("<4sHHLL", b"LOBJ", 16, 1, 32 + len(z300), 10) + struct.pack("<H6xL4x", 2, declared)
               + z300)
        (d / f"container_{name}.blf").write_bytes(blf_head + obj)
        case(f"blf_container_bomb_{name}", ["validate", d / f"container_{name}.blf", "--dbc", ok_dbc],
             "over the limit" if declared > 1024 else "inflates to more than the 1024 bytes it declares", warm=wc)

    # a DBC a mapping names may lie anywhere (labs share a ../dbc/ folder, issue 20 item 3), but it
    # must be a regular file within the size cap, and its contents are never echoed
    for name, value, expect in (("absolute", "/etc/passwd", "not a readable DBC file"),
                                ("dotdot", "../../../../../../../../etc/passwd", "not a readable DBC file"),
                                ("device", "/dev/zero", "not a regular file")):
        m = d / f"dbc_{name}.toml"
        m.write_text(f'[can]\ndbc = "{value}"\n[channels]\n"battery.voltage" = "M.S"\n')
        case(f"mapping_dbc_{name}_system_file", ["validate", frames, "--mapping", m], expect, warm=wc)
    case("dbc_on_the_command_line_is_a_system_file", ["validate", frames, "--dbc", "/etc/passwd"],
         "not a readable DBC file", warm=wc)
    veh = d / "veh"
    veh.mkdir()
    for name, value, expect in (
        ("etc_passwd", "/etc/passwd", "leads outside"),
        ("dev_zero", "/dev/zero", "leads outside"),
        ("symlink_to_dev_zero", "zero_link.csv", "leads outside"),
        ("directory", "subdir", "map file is a directory"),
        ("fifo", "fifo.csv", "map file is not a regular file"),
    ):
        v = vehicle_copy(veh, name, {"full_load": f'"{value}"'})
        if name == "symlink_to_dev_zero":
            os.symlink("/dev/zero", v / value)
        elif name == "directory":
            (v / value).mkdir()
        elif name == "fifo":
            os.mkfifo(v / value)
        case(f"vehicle_map_{name}", ["validate", good, "--vehicle", v], expect, warm=[["validate", missing]])
    (d / "ecms").mkdir()
    ecms = vehicle_copy(d / "ecms", "bus", {"tables": '"../../X.csv"'})
    case("ecms_tables_outside_the_vehicle_dir", ["ecms-tables", "--vehicle", ecms], "leads outside",
         warm=[["validate", missing]])

    # names and paths reaching the terminal and JUnit XML; NaN in a column no check uses
    odd = native_csv(d / "run\x1b[31m\x01.csv")
    case("control_characters_in_run_path_junit", ["validate", odd, "--junit", d / "out.xml"], None, code=(0, 1),
         warm=[["validate", good, "-q"]], seconds=5.0)
    n = 400
    nan_col = np.ones(n)
    nan_col[17] = np.nan
    nan_run = native_csv(d / "nan.csv", n, {"aux.temperature": nan_col, "aux.dead": np.full(n, np.nan)})
    case("nan_in_a_column_no_check_uses", ["validate", nan_run, "-q"],
         "channel 'aux.dead' left out (0 sample(s) with a value)", code=(0, 1), warm=[["validate", good, "-q"]],
         seconds=5.0)
    return cases


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    cases = build_cases(d)
    (d / "cases.json").write_text(json.dumps(cases))
    env = {**os.environ, "COLUMNS": "200"}
    subprocess.run([sys.executable, str(WORKER), str(d / "cases.json"), str(d / "out.json")], check=True,
                   timeout=600, env=env, cwd=d)
    out = json.loads((d / "out.json").read_text())
    yield {c["id"]: (c, out[c["id"]]) for c in cases}, d


CASE_IDS = [c for c in (
    "baseline_missing_file", "mcap_zstd_chunk_1GiB_correct_size", "mcap_zstd_chunk_lying_size",
    "mcap_lz4_chunk_300MiB_correct_size", "mcap_lz4_chunk_lying_size", "mcap_200MB_zstd_bomb",
    "mcap_stamps_span_1e7_s", "csv_stamps_span_1e7_s", "rate_1e9", "rate_inf", "rate_nan", "rate_0", "rate_-5",
    "mapping_rate_hz_tiny", "mapping_rate_hz_infinite", "rate_5000_on_the_1313_s_sample", "mapping_scale_abc",
    "mapping_negative_density", "mapping_nested_10000_deep", "dbc_signal_65_bits", "dbc_signal_100_bits",
    "dbc_far_start_bit", "dbc_signal_beyond_frame", "dbc_overlapping_signals", "candump_80MB_of_newlines",
    "csv_one_100MB_line", "csv_20MB_cell_echoed_as_excerpt", "mcap_1e5_distinct_json_keys",
    "mcap_json_payload_straddles_message_boundary", "mcap_topic_with_invalid_utf8",
    "ansi_escapes_in_topic_and_field_names", "csv_gz_inflating_past_the_cap", "mcap_gz_inflating_past_the_cap",
    "mf4_dz_block_bomb_correct_size", "mf4_dz_block_bomb_lying_size", "blf_container_bomb_correct_size",
    "blf_container_bomb_lying_size", "mapping_dbc_absolute_system_file", "mapping_dbc_dotdot_system_file",
    "mapping_dbc_device_system_file",
    "dbc_on_the_command_line_is_a_system_file", "vehicle_map_etc_passwd", "vehicle_map_dev_zero",
    "vehicle_map_symlink_to_dev_zero", "vehicle_map_directory", "vehicle_map_fifo",
    "ecms_tables_outside_the_vehicle_dir", "control_characters_in_run_path_junit", "nan_in_a_column_no_check_uses",
)]


@pytest.mark.parametrize("case_id", CASE_IDS)
def test_hostile_input(results, case_id):
    table, d = results
    case, r = table[case_id]
    codes = list(case["exit"]) if isinstance(case["exit"], (list, tuple)) else [case["exit"]]
    text = r["stdout"] + r["stderr"]
    assert r["code"] in codes, (r["code"], r["stderr"][-2000:])
    assert "Traceback" not in text
    if case["exit"] == 2:
        line = r["stderr"].strip()
        assert line.count("\n") == 0 and line.startswith("error: "), line[:500]
        assert len(line) <= 1100
    if case["expect"] is not None:
        assert case["expect"] in r[case["stream"]], r[case["stream"]][-1000:]
    assert "\x1b" not in text  # nothing from a file reaches the terminal as a control sequence
    assert "root:" not in text  # no line of /etc/passwd is ever quoted
    assert r["wall"] < time_bound(case["seconds"]), f"{r['wall']:.2f} s"
    assert r["peak_mib"] < MEMORY_BOUND_MIB, f"{r['peak_mib']:.0f} MiB above the resident size before"


def test_junit_of_a_run_path_with_control_characters_is_valid_xml(results):
    table, d = results
    xml = (d / "out.xml").read_bytes()
    root = ET.fromstring(xml)  # raises on an invalid document
    assert root.tag == "testsuites" and b"\x1b" not in xml and b"\x01" not in xml
    assert "run\\x1b[31m\\x01.csv" in xml.decode()


def test_nothing_is_written_outside_the_vehicle_dir(results):
    table, d = results
    assert not (d / "X.csv").exists() and not (d / "ecms" / "X.csv").exists()


def test_gzip_input_killed_midway_leaves_nothing_behind(tmp_path):
    """Inflating a .gz goes to an anonymous memory file: a killed process leaves no temp file."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    src = gz(tmp_path / "big.csv.gz", b"0" * MIB, 200)
    env = {**os.environ, "TMPDIR": str(tmp), "HEVVAL_MAX_INFLATED": str(4 << 30)}
    p = subprocess.Popen([sys.executable, "-m", "hevval", "validate", str(src)], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 30
    inflating = False
    # kill it while it inflates: as soon as it holds the inflate target open (a memfd, or
    # anything it made in TMPDIR)
    while time.monotonic() < deadline and p.poll() is None and not inflating:
        try:
            fds = [os.readlink(f) for f in Path(f"/proc/{p.pid}/fd").iterdir()]
        except OSError:
            fds = []
        inflating = any("hevval-gunzip" in f for f in fds) or any(tmp.iterdir())
        time.sleep(0.01)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert inflating, "never saw the inflate target"
    assert list(tmp.iterdir()) == []


def test_blocked_lag_correlation_equals_direct_sums():
    """The long-series lag search (blocked FFT) against direct dot products at every lag."""
    from hevval.metrics import fit

    rng = np.random.default_rng(3)
    n, k = 200_000, 150
    x = np.cumsum(rng.normal(size=n))
    y = np.roll(x, 37) + rng.normal(size=n) * 0.1
    xc, yc = x - x.mean(), y - y.mean()
    raw, ey, ex = fit._blocked_correlation(xc, yc, k)
    lags = range(-k, k + 1)
    ref = np.array([yc[max(j, 0):n + min(j, 0)] @ xc[max(-j, 0):n - max(j, 0)] for j in lags])
    ref_ey = np.array([yc[max(j, 0):n + min(j, 0)] @ yc[max(j, 0):n + min(j, 0)] for j in lags])
    ref_ex = np.array([xc[max(-j, 0):n - max(j, 0)] @ xc[max(-j, 0):n - max(j, 0)] for j in lags])
    np.testing.assert_allclose(raw, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    np.testing.assert_allclose(ey, ref_ey, rtol=1e-12)
    np.testing.assert_allclose(ex, ref_ex, rtol=1e-12)


def test_toml_depth_guard_is_iterative():
    from hevval.core.schema import depth

    doc: dict = {}
    node = doc
    for _ in range(5000):
        node["a"] = {}
        node = node["a"]
    assert depth(doc, 32) == -1 and depth({"a": [1, {"b": 2}]}, 32) == 3


@pytest.mark.parametrize("kind,text,expect", [
    ("mapping", '[channels]\n"battery.voltage" = { source = "v", offset = inf }\n',
     'channels."battery.voltage".offset: expected a finite number, got inf'),
    ("mapping", '[channels]\n"battery.voltage" = { source = { a = 1 } }\n',
     'channels."battery.voltage".source: expected a signal name'),
    ("mapping", '[time]\nrate_hz = 1e6\n[channels]\n"battery.voltage" = "v"\n',
     "[time] rate_hz: expected a finite number in (0, 10000], got 1000000.0"),
    ("gates", "[battery_voltage]\nslope = { min = nan }\n", "[battery_voltage] slope.min: expected a finite number"),
    ("gates", '[battery_voltage]\nslope = [0.9, "1.1"]\n', "[battery_voltage] slope.max: expected a finite number"),
    ("gates", "x = " + "{ a = " * 40 + "1" + " }" * 40 + "\n", "nests tables or arrays more than 32 deep"),
])
def test_toml_values_are_typed_and_range_checked(tmp_path, kind, text, expect):
    """Item 5 in process (the CLI rows are above): file, key and expected type/range."""
    from hevval.validation.checks import CHECKS
    from hevval.core.errors import HevvalInputError
    from hevval.ingest.mapping import load
    from hevval.metrics.gates import load_gates

    p = tmp_path / f"{kind}.toml"
    p.write_text(text)
    with pytest.raises(HevvalInputError) as e:
        load(p) if kind == "mapping" else load_gates(p, {c.name for c in CHECKS})
    assert str(e.value).startswith(f"{p}: ") and expect in str(e.value), str(e.value)


@pytest.mark.parametrize("edit,expect", [
    ({"mass_kg": "-15000.0"}, "'mass_kg' must be positive"),
    ({"mass_kg": "nan"}, "'mass_kg' must be a number, got nan"),
    ({"capacity_Ah": '"lots"'}, "'capacity_Ah' must be a number, got 'lots'"),
])
def test_vehicle_values_are_typed_and_range_checked(tmp_path, edit, expect):
    from hevval.core.errors import HevvalInputError
    from hevval.models.params import load_vehicle

    v = vehicle_copy(tmp_path, "bus", edit)
    with pytest.raises(HevvalInputError, match=expect.replace("(", r"\(").replace(")", r"\)")):
        load_vehicle(v)


def test_error_lines_are_escaped_and_capped():
    from hevval.core.errors import HevvalInputError

    e = HevvalInputError("run\x1b[2J.csv", "bad cell 'x" + "y" * 5000 + "'\r\n")
    text = str(e)
    assert "\x1b" not in text and "\r" not in text and "\\x1b[2J" in text and len(text) <= 1004
