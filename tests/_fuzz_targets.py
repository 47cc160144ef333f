"""Fuzz targets of every reader, shared by ``tests/test_fuzz_readers.py`` (short, fixed seed,
in CI) and ``benchmarks/fuzz.py`` (long runs).

A target takes the bytes of one file and feeds them to hevval the way a user's
file would be: it may raise :class:`~hevval.core.errors.HevvalInputError` (bad
input, exit 2); any other exception is a crash.  Seeds are the real and
conformance files in ``tests/data`` plus small files of each format made here
(python-can's writers for ASC, TRC and BLF; hevval's own writer for MCAP and
CSV), so a mutation starts from something the reader accepts.
"""

from __future__ import annotations

import functools
import os
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
REGRESSIONS = DATA / "fuzz-regressions"

DBC_TEXT = """VERSION ""

NS_ :

BS_:

BU_: ECU

BO_ 291 Battery: 8 ECU
 SG_ Voltage : 0|16@1+ (0.1,0) [0|1000] "V" ECU
 SG_ Current : 16|16@1- (0.1,0) [-1000|1000] "A" ECU
 SG_ Mode : 32|4@1+ (1,0) [0|15] "" ECU

BO_ 2566844926 EEC1: 8 ECU
 SG_ EngSpeed : 24|16@1+ (0.125,0) [0|8031.875] "rpm" ECU

VAL_ 291 Mode 0 "off" 1 "on" ;
"""

MAPPING_TEXT = """[time]
unit = "s"

[can]
dbc = ["fuzz.dbc"]

[channels]
"battery.voltage" = { source = "Battery.Voltage", unit = "V" }
"battery.current" = { source = "Battery.Current", unit = "A", sign = -1 }
"engine.speed" = { source = "EEC1.EngSpeed", unit = "rpm", scale = 1.0, offset = 0.0 }
"""


def _messages():
    import can

    out = []
    for i in range(20):
        t = 1.0 + 0.05 * i
        v = int(6000 + 10 * i).to_bytes(2, "little")
        c = int(-50 + 5 * i).to_bytes(2, "little", signed=True)
        out.append(can.Message(timestamp=t, arbitration_id=0x123, is_extended_id=False,
                               data=v + c + bytes([i % 2, 0, 0, 0]), channel=0))
        out.append(can.Message(timestamp=t + 0.01, arbitration_id=0x18FEF1FE,
                               is_extended_id=True, data=bytes([0, 0, 0]) + int(8000 + i).to_bytes(2, "little")
                               + bytes(3), channel=0))
    return out


def _write_can(suffix: str) -> bytes:
    import can

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"seed{suffix}"
        writer = {".asc": can.ASCWriter, ".trc": can.TRCWriter, ".blf": can.BLFWriter}[suffix](str(p))
        for m in _messages():
            writer.on_message_received(m)
        writer.stop()
        return p.read_bytes()


def _candump() -> bytes:
    lines = [f"({m.timestamp:.6f}) can0 {m.arbitration_id:03X}#{bytes(m.data).hex().upper()}" if not m.is_extended_id
             else f"({m.timestamp:.6f}) can0 {m.arbitration_id:08X}#{bytes(m.data).hex().upper()}" for m in _messages()]
    return ("\n".join(lines) + "\n").encode()


def _native_run():
    from hevval.core.run import Run

    t = np.arange(40) / 20.0
    return Run.from_arrays(t, {"battery.voltage": 600 + t, "battery.current": 10 * np.sin(t),
                               "battery.soc": 0.6 - 0.001 * t, "vehicle.speed": 2 * t})


def _written(suffix: str) -> bytes:
    from hevval import ingest
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"seed{suffix}"
        ingest.write(_native_run(), p)
        return p.read_bytes()


def _files(pattern: str, limit: int = 6, max_bytes: int = 300_000) -> list[bytes]:
    found = sorted(p for p in DATA.rglob(pattern) if p.is_file() and p.stat().st_size <= max_bytes)
    return [p.read_bytes() for p in found[:limit]]


@functools.cache
def seeds(target: str) -> tuple[bytes, ...]:
    """The seed files of ``target`` (small: a mutation of each is parsed per example)."""
    if target == "mcap":
        conf = sorted((DATA / "mcap-conformance").rglob("*.mcap"))
        picks = [p.read_bytes() for p in conf if "TenMessages" in p.name][:4]
        return (_written(".mcap"), *picks)
    if target == "csv":
        return (_written(".csv"), *_files("*.csv", 2, 20_000))
    if target == "candump":
        real = DATA / "css-canedge" / "kia-ev6-uds" / "2F6913DB_00001089_00000001-63BEF5CD.candump.log"
        head = real.read_bytes()[:4000]
        return (_candump(), head[:head.rindex(b"\n") + 1])
    if target in ("asc", "trc", "blf"):
        return (_write_can("." + target),)
    if target == "mf4":
        return tuple(_files("*.MF4", 1, 200_000))
    if target == "dbc":
        return (DBC_TEXT.encode(), *_files("*.dbc", 4, 60_000))
    if target == "mapping":
        return (MAPPING_TEXT.encode(), *_files("*.toml", 2))
    if target == "gates":
        return ((ROOT / "datasets" / "gates" / "default.toml").read_bytes(),)
    if target == "vehicle":
        return ((ROOT / "datasets" / "vehicles" / "reference_bus" / "vehicle.toml").read_bytes(),)
    raise KeyError(target)


TARGETS = ("mcap", "csv", "candump", "asc", "trc", "blf", "mf4", "dbc", "mapping", "gates", "vehicle")
SUFFIX = {"mcap": ".mcap", "csv": ".csv", "candump": ".log", "asc": ".asc", "trc": ".trc", "blf": ".blf",
          "mf4": ".mf4", "dbc": ".dbc", "mapping": ".toml", "gates": ".toml", "vehicle": ".toml"}


def run(target: str, data: bytes, workdir: str | os.PathLike) -> None:
    """Feed ``data`` to hevval as a ``target`` file in ``workdir``; only bad-input errors may escape."""
    from hevval import ingest
    from hevval.core.errors import HevvalInputError

    d = Path(workdir)
    (d / "fuzz.dbc").write_text(DBC_TEXT)
    p = d / ("input" + SUFFIX[target])
    p.write_bytes(data)
    try:
        if target in ("mcap", "csv"):
            ingest.read(p)
        elif target in ("candump", "asc", "trc", "blf", "mf4"):
            ingest.read(p, dbc=d / "fuzz.dbc")
        elif target == "dbc":
            (d / "frames.log").write_bytes(_candump())
            ingest.read(d / "frames.log", dbc=p)
        elif target == "mapping":
            (d / "frames.log").write_bytes(_candump())
            ingest.read(d / "frames.log", mapping=p)
        elif target == "gates":
            from hevval.validation.checks import CHECKS
            from hevval.metrics.gates import load_gates

            load_gates(p, {c.name for c in CHECKS})
        elif target == "vehicle":
            import shutil

            from hevval.models.params import load_vehicle

            veh = d / "veh"
            if not veh.exists():
                shutil.copytree(ROOT / "datasets" / "vehicles" / "reference_bus", veh)
            (veh / "vehicle.toml").write_bytes(data)
            load_vehicle(veh)
    except HevvalInputError:
        pass


def mutate(rng: np.random.Generator, data: bytes) -> bytes:
    """A few random byte-level edits of ``data`` (flip, overwrite with a boundary integer,
    insert, delete, duplicate a slice, truncate)."""
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 5))):
        n = len(b)
        pos = int(rng.integers(0, n)) if n else 0
        op = int(rng.integers(0, 6))
        if op == 0 and n:
            b[pos] ^= 1 << int(rng.integers(0, 8))
        elif op == 1 and n:
            width = int(rng.choice([1, 2, 4, 8]))
            val = int(rng.choice([0, 1, 0x7F, 0x80, 0xFF, 0x7FFF, 0xFFFF, 0x7FFFFFFF, 0xFFFFFFFF, 2**63 - 1, 2**64 - 1]))
            b[pos:pos + width] = (val & ((1 << 8 * width) - 1)).to_bytes(width, "little")
        elif op == 2:
            chunk = bytes(rng.integers(0, 256, int(rng.integers(1, 16)), dtype=np.uint8))
            b[pos:pos] = rng.choice([chunk, b"\n", b",", b"#", b"[", b"{", b'"', b"\x00", b"nan", b"1e308"])
        elif op == 3 and n:
            del b[pos:pos + int(rng.integers(1, 32))]
        elif op == 4 and n:
            end = min(n, pos + int(rng.integers(1, 64)))
            b[pos:pos] = b[pos:end]
        elif n:
            del b[pos:]
    return bytes(b)


def regression_inputs() -> list[tuple[str, Path]]:
    """Committed crashing inputs: ``tests/data/fuzz-regressions/<target>/<name>``."""
    if not REGRESSIONS.is_dir():
        return []
    return [(t.name, f) for t in sorted(REGRESSIONS.iterdir()) if t.is_dir() for f in sorted(t.iterdir())
            if f.is_file() and f.name != "README.md"]
