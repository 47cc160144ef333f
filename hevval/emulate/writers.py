"""Writing an emulated bench log in every format hevval reads.

* ``.mcap``: native layout, each stream's messages at its own stamps (one
  topic may carry several streams, e.g. ``/engine`` gets the ECU frames at
  50 Hz and the fuel meter at 10 Hz);
* ``.csv`` (``.csv.gz``): what a bench DAQ exporting on one 20 Hz time base
  writes, native layout;
* ``.log`` (``.log.gz``) + ``.dbc``: a candump ``-l`` log of the bench's two
  CAN buses (``can0`` the vehicle CAN, ``can1`` the DAQ's CAN output) with
  its DBC in engineering units, and a mapping TOML for ``hevval validate``;
* ``.mf4``: an MDF4 channel file, one channel group per stream.

Everything is deterministic in the seed: no wall clock goes into a file.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from hevval.core.atomic import atomic_path, write_text
from hevval.emulate.bench import BenchLog
from hevval.core.errors import HevvalInputError

#: CAN representation of each channel: (DBC signal name, DBC unit, mapping unit, factor from SI, scale, signed)
CAN_SIGNALS = {
    "engine.speed": ("EngSpeed", "rpm", "rpm", 60 / (2 * math.pi), 0.125, False),
    "engine.torque": ("EngTorque", "Nm", "N m", 1.0, 1.0, True),
    "engine.throttle": ("Throttle", "%", "%", 100.0, 0.4, False),
    "engine.throttle_cmd": ("ThrottleCmd", "%", "%", 100.0, 0.4, False),
    "engine.mode": ("EngMode", "", None, 1.0, 1.0, False),
    "engine.fuel_rate": ("FuelRate", "g/s", "g/s", 1e3, 0.001, False),
    "motor.torque": ("MotTorque", "Nm", "N m", 1.0, 0.5, True),
    "motor.torque_cmd": ("MotTorqueCmd", "Nm", "N m", 1.0, 0.5, True),
    "motor.speed": ("MotSpeed", "rpm", "rpm", 60 / (2 * math.pi), 0.5, True),
    "battery.current": ("PackCurrent", "A", "A", 1.0, 0.01, True),
    "battery.voltage": ("PackVoltage", "V", "V", 1.0, 0.01, False),
    "battery.soc": ("SOC", "%", "%", 100.0, 0.1, False),
    "clutch.position": ("ClutchPos", "deg", "deg", 180 / math.pi, 0.05, False),
    "clutch.position_cmd": ("ClutchPosCmd", "deg", "deg", 180 / math.pi, 0.05, False),
    "clutch.state": ("ClutchState", "", None, 1.0, 1.0, False),
    "clutch.speed": ("ClutchSpeed", "rpm", "rpm", 60 / (2 * math.pi), 0.5, True),
    "amt.gear": ("Gear", "", None, 1.0, 1.0, False),
    "amt.gear_cmd": ("GearCmd", "", None, 1.0, 1.0, False),
    "amt.state": ("AmtState", "", None, 1.0, 1.0, False),
    "amt.input_speed": ("InputSpeed", "rpm", "rpm", 60 / (2 * math.pi), 0.5, True),
    "amt.output_speed": ("OutputSpeed", "rpm", "rpm", 60 / (2 * math.pi), 0.25, True),
    "amt.output_torque": ("OutputTorque", "Nm", "N m", 1.0, 0.5, True),
    "vehicle.speed": ("RollerSpeed", "km/h", "km/h", 3.6, 0.002, False),
    "vehicle.brake_torque": ("BrakeTorque", "Nm", "N m", 1.0, 1.0, False),
    "driver.accel_pedal": ("AccelPedal", "%", "%", 100.0, 0.4, False),
    "driver.brake_pedal": ("BrakePedal", "%", "%", 100.0, 0.4, False),
    "cycle.speed_ref": ("CycleSpeed", "km/h", "km/h", 3.6, 0.01, False),
    "hcu.demand_torque": ("DemandTorque", "Nm", "N m", 1.0, 0.5, True),
    "hcu.engine_torque_target": ("EngTorqueTarget", "Nm", "N m", 1.0, 0.5, True),
    "hcu.motor_torque_target": ("MotTorqueTarget", "Nm", "N m", 1.0, 0.5, True),
    "hcu.mode": ("HcuMode", "", None, 1.0, 1.0, False),
    "hcu.mu": ("EquivFactor", "", None, 1.0, 0.001, False),
    "hcu.shift_phase": ("ShiftPhase", "", None, 1.0, 1.0, False),
    "hcu.clutch_phase": ("ClutchPhase", "", None, 1.0, 1.0, False),
}
SIGNALS_PER_FRAME = 4  # 16-bit signals in a classic 8-byte frame
BASE_ID = 0x300


FORMATS = (".mcap", ".csv", ".parquet", ".log", ".mf4")


def _kind(path: Path) -> str:
    suffixes = [s.lower() for s in path.suffixes]
    return suffixes[-2] if len(suffixes) >= 2 and suffixes[-1] == ".gz" else path.suffix.lower()


def check_path(path) -> None:
    """Refuse an output format emulate cannot write, before any work is done."""
    path = Path(path)
    kind = _kind(path)
    if kind not in FORMATS or (path.suffix.lower() == ".gz" and kind not in (".csv", ".log")):
        raise HevvalInputError(path, "emulate writes .mcap, .csv[.gz], .parquet, .log[.gz] (candump + .dbc) or .mf4")
    if kind == ".mf4":
        from hevval.core.errors import require_extra

        require_extra("asammdf", "mdf", "writing MDF4", path)


def write(log: BenchLog, path, mcap_encoding: str = "cdr") -> list[Path]:
    """Write ``log`` by the suffix of ``path``; returns every file written (a candump log brings its DBC
    and mapping).  ``mcap_encoding``: ``"cdr"`` or ``"json"`` messages in an MCAP file."""
    path = Path(path)
    check_path(path)
    kind = _kind(path)
    if kind == ".mcap":
        write_mcap(log, path, encoding=mcap_encoding)
        return [path]
    if kind in (".csv", ".parquet"):
        from hevval import ingest
        ingest.write(log.to_run(20.0), path)
        return [path]
    if kind == ".log":
        return write_candump(log, path)
    write_mf4(log, path)
    return [path]


# -- MCAP -------------------------------------------------------------------------------

def stream_topics(log: BenchLog, encoding: str = "cdr") -> tuple[list[str], dict[str, str]]:
    """The MCAP topic of each stream of ``log`` and the subsystem of each topic not named after one.

    A subsystem logged by one device is its topic (``/motor``).  In CDR, where a topic's records
    share one layout, the devices of a subsystem logged by several get a topic each, as a bench
    logger writes them (``/engine/eec`` at 50 Hz, ``/engine/fuel`` at 10 Hz), named back to
    their subsystem by the channel metadata ``hevval.prefix``.  In JSON they share the
    subsystem's topic, as hevval always wrote them."""
    from collections import Counter

    shared = Counter(ms.stream.topic for ms in log.streams)
    topics, prefixes = [], {}
    for ms in log.streams:
        topic = ms.stream.topic
        if encoding == "cdr" and shared[topic] > 1:
            sub = topic.lstrip("/")
            topic = f"{ms.stream.topic}/{ms.stream.name.lower()}"
            prefixes[topic] = sub
        topics.append(topic)
    return topics, prefixes


def write_mcap(log: BenchLog, path, encoding: str = "cdr") -> None:
    """The streams of ``log`` at their own stamps, every file with message indexes (Foxglove needs
    them), SI units in the schemas."""
    from hevval.core.channels import unit_of
    from hevval.ingest.mcap import write_streams

    topics, prefixes = stream_topics(log, encoding)
    streams = [(topic, ms.stamps, {ch.partition(".")[2]: v for ch, v in ms.values.items()})
               for topic, ms in zip(topics, log.streams)]
    units = {ch: unit_of(ch) for ms in log.streams for ch in ms.values if unit_of(ch)}
    write_streams(path, streams, start_time=log.start_time, metadata={"hevval.emulate": log.metadata()},
                  encoding=encoding, units=units, prefixes=prefixes)


# -- candump + DBC ----------------------------------------------------------------------

def _frames_layout(log: BenchLog):
    """[(stream, frame id, bus, [channels])]: each stream split into frames of 4 signals."""
    out, fid = [], BASE_ID
    for ms in log.streams:
        chans = [c for c in ms.values if c in CAN_SIGNALS]
        bus = "can0" if ms.stream.logger == "can" else "can1"
        for k in range(0, len(chans), SIGNALS_PER_FRAME):
            part = chans[k:k + SIGNALS_PER_FRAME]
            suffix = "" if len(chans) <= SIGNALS_PER_FRAME else str(k // SIGNALS_PER_FRAME + 1)
            out.append((ms, fid, bus, f"{ms.stream.name}{suffix}", part))
            fid += 1
    return out


def dbc_text(log: BenchLog) -> str:
    """The DBC of the emulated bench's CAN buses (cantools writes it)."""
    import cantools
    from cantools.database.can import Message, Signal

    messages = []
    for ms, fid, _bus, name, chans in _frames_layout(log):
        sigs = []
        for k, ch in enumerate(chans):
            sname, unit, _mu, _f, scale, signed = CAN_SIGNALS[ch]
            lo = -32768 * scale if signed else 0.0
            hi = (32767 if signed else 65535) * scale
            sigs.append(Signal(sname, start=16 * k, length=16, byte_order="little_endian", is_signed=signed,
                               conversion=cantools.database.conversion.BaseConversion.factory(scale=scale, offset=0),
                               minimum=lo, maximum=hi, unit=unit, comment=f"hevval channel {ch}"))
        messages.append(Message(frame_id=fid, name=name, length=8, signals=sigs,
                                comment=f"{ms.stream.rate:g} Hz, {ms.stream.logger} logger"))
    db = cantools.database.can.Database(messages=messages)
    return db.as_dbc_string()


def mapping_text(log: BenchLog, dbc_name: str) -> str:
    lines = [f"# Mapping of the emulated bench's CAN log (DBC: {dbc_name}) onto hevval's channels.",
             "[can]", f'dbc = ["{dbc_name}"]', "", "[channels]"]
    for _ms, _fid, _bus, name, chans in _frames_layout(log):
        for ch in chans:
            sname, _unit, munit, _f, _scale, _signed = CAN_SIGNALS[ch]
            unit = f', unit = "{munit}"' if munit else ""
            lines.append(f'"{ch}" = {{ source = "{name}.{sname}"{unit} }}')
    return "\n".join(lines) + "\n"


def candump_text(log: BenchLog) -> str:
    rows = []  # (stamp, line)
    for ms, fid, bus, _name, chans in _frames_layout(log):
        n = ms.stamps.size
        data = np.zeros((n, 8), dtype=np.uint8)
        for k, ch in enumerate(chans):
            _s, _u, _m, f, scale, signed = CAN_SIGNALS[ch]
            raw = np.round(ms.values[ch] * f / scale)
            raw = np.clip(raw, -32768, 32767) if signed else np.clip(raw, 0, 65535)
            word = raw.astype(np.int64).astype(np.uint16) if signed else raw.astype(np.uint16)
            data[:, 2 * k:2 * k + 2] = word.astype("<u2").view(np.uint8).reshape(n, 2)
        hexes = [bytes(r).hex().upper() for r in data]
        stamps = log.start_time + ms.stamps
        rows += [(s, f"({s:.6f}) {bus} {fid:03X}#{h}") for s, h in zip(stamps.tolist(), hexes)]
    rows.sort(key=lambda r: r[0])
    return "\n".join(r[1] for r in rows) + "\n"


def write_candump(log: BenchLog, path) -> list[Path]:
    """candump ``-l`` log (gzip if the name ends in .gz), its DBC and a mapping beside it."""
    import gzip

    path = Path(path)
    stem = path.name[: -len(".log.gz")] if path.name.endswith(".log.gz") else path.stem
    dbc = path.with_name(stem + ".dbc")
    toml = path.with_name(stem + ".toml")
    text = candump_text(log).encode()
    with atomic_path(path) as tmp:
        if path.suffix.lower() == ".gz":
            with open(tmp, "wb") as raw, gzip.GzipFile(filename="", fileobj=raw, mode="wb", mtime=0) as f:
                f.write(text)
        else:
            tmp.write_bytes(text)
    write_text(dbc, dbc_text(log))
    write_text(toml, mapping_text(log, dbc.name))
    return [path, dbc, toml]


# -- MF4 --------------------------------------------------------------------------------

def write_mf4(log: BenchLog, path) -> None:
    """MDF4 channel file: one group per stream, channels under canonical names in SI units."""
    import datetime as dt

    from asammdf import MDF, Signal

    from hevval.core.channels import unit_of

    mdf = MDF(version="4.10")
    mdf.header.start_time = dt.datetime.fromtimestamp(log.start_time, tz=dt.timezone.utc)
    for ms in log.streams:
        # float32 samples, as bench recorders store them; stamps stay float64
        sigs = [Signal(samples=np.asarray(v, dtype=np.float32), timestamps=ms.stamps, name=ch,
                       unit=unit_of(ch) or "", comment=f"{ms.stream.name} {ms.stream.rate:g} Hz")
                for ch, v in ms.values.items()]
        mdf.append(sigs, comment=ms.stream.name)
    with atomic_path(path) as tmp:
        written = Path(mdf.save(tmp.with_suffix(".mf4"), overwrite=True, compression=2))
        os.replace(written, tmp)
        _pin_file_history(tmp, int(round(log.start_time * 1e9)))
    mdf.close()


def _pin_file_history(path: Path, ns: int) -> None:
    """Set the time of every MDF4 file-history (FH) block to ``ns`` [ns, UTC].

    asammdf stamps the FH block with the wall clock at saving; the log's own
    start time makes the file depend on the seed only.  FH layout (ASAM MDF
    4.1): id, reserved, length, link count, 2 links, then abs_time (u64 ns),
    tz_offset_min (i16), dst_offset_min (i16).
    """
    import struct

    buf = bytearray(path.read_bytes())
    at = buf.find(b"##FH")
    while at >= 0:
        struct.pack_into("<Qhh", buf, at + 40, ns, 0, 0)
        at = buf.find(b"##FH", at + 4)
    path.write_bytes(bytes(buf))
