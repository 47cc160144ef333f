"""Read speed of the MCAP reader against the mcap library's own decode loop.

Builds a native-layout bench log (100 Hz, 8 topics, 40 fields, realistic
signals) in a temporary directory, then times the median of several runs of

(a) ``make_reader(f).iter_decoded_messages(decoder_factories=[JSON])``
    collecting one pandas DataFrame per topic, and
(b) ``hevval.ingest.read(path)`` (scan, decode, resample to 20 Hz),

and checks that (a) and (b) hold identical values: (a)'s frames resampled by
the same :meth:`Run.from_signals` must equal (b) bit for bit.

    python benchmarks/bench_mcap_ingest.py              # 10 min of log
    python benchmarks/bench_mcap_ingest.py --minutes 60
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's hevval

from hevval import ingest  # noqa: E402
from hevval.core.run import Run, RunMeta, Signal  # noqa: E402

RATE = 100.0  # Hz

FIELDS = {
    "engine": ["throttle_cmd", "throttle", "speed", "torque", "fuel_rate", "mode", "speed_cmd"],
    "motor": ["torque_cmd", "torque", "speed", "electric_power"],
    "battery": ["current", "voltage", "soc", "power"],
    "clutch": ["position_cmd", "position", "speed", "state", "torque"],
    "amt": ["gear_cmd", "gear", "state", "input_speed", "output_speed", "output_torque"],
    "vehicle": ["speed", "brake_torque", "distance", "acceleration"],
    "driver": ["accel_pedal", "brake_pedal"],
    "hcu": ["demand_torque", "engine_torque_target", "motor_torque_target", "mode", "mu",
            "shift_phase", "clutch_phase", "demand_power"],
}


def bench_run(minutes: float, seed: int = 1) -> Run:
    """A drive-cycle-like run: speeds from a smoothed random cycle, gears from
    speed, noisy sensors, so the JSON payloads have full-length floats."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(minutes * 60 * RATE)) / RATE
    v = np.clip(np.convolve(rng.normal(0, 1, t.size).cumsum() * 0.05, np.ones(500) / 500, "same"), 0, None)
    v = np.abs(v) * 8 + 0.5 * np.abs(np.sin(t / 37))
    gear = np.clip(np.floor(v / 4) + 1, 1, 6)
    w_in = v / 0.33 * np.array([0, 3.5, 2.1, 1.4, 1.0, 0.8, 0.65])[gear.astype(int)] * 4.1
    noise = lambda s: rng.normal(0, s, t.size)  # noqa: E731
    data = {}
    for topic, fields in FIELDS.items():
        for f in fields:
            name = f"{topic}.{f}"
            if f in ("gear", "gear_cmd"):
                data[name] = gear
            elif f.endswith(("mode", "state", "phase")):
                data[name] = (np.floor(t / 7) % 3).astype(float)
            elif "speed" in f:
                data[name] = (w_in if topic != "vehicle" else v) + noise(0.05)
            elif f == "soc":
                data[name] = 0.6 - t / t[-1] * 0.05 + noise(1e-4)
            elif f == "voltage":
                data[name] = 350 + noise(0.5)
            else:
                data[name] = 50 * np.sin(t / 11 + len(f)) + noise(1.0)
    return Run.from_arrays(t, data, meta=RunMeta(start_time=1_760_000_000.123456))


def mcap_library_frames(path: Path, loads=json.loads):
    """The mcap library's own loop: decode every message (with ``loads``: the standard
    library's json, or orjson as a fast JSON baseline), one DataFrame per topic."""
    import pandas as pd
    from mcap.decoder import DecoderFactory
    from mcap.reader import make_reader

    class JsonDecoderFactory(DecoderFactory):
        def decoder_for(self, message_encoding, schema):
            return loads if message_encoding == "json" else None

    rows: dict[str, list] = {}
    times: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[JsonDecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            rows.setdefault(channel.topic, []).append(decoded)
            times.setdefault(channel.topic, []).append(message.log_time)
    frames = {}
    for topic, r in rows.items():
        df = pd.DataFrame(r)
        df.insert(0, "log_time", np.array(times[topic], dtype=np.uint64))
        frames[topic] = df
    return frames


def frames_to_run(frames) -> Run:
    t0 = min(int(df["log_time"].min()) for df in frames.values())
    sig = {}
    for topic, df in frames.items():
        t = (df["log_time"].to_numpy(np.uint64) - np.uint64(t0)).astype(float) / 1e9
        for col in df.columns[1:]:
            sig[f"{topic.lstrip('/')}.{col}"] = Signal(t, df[col].to_numpy(float))
    return Run.from_signals(sig)


def median_time(fn, repeats: int):
    out, ts = None, []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="log length [min] (default 10)")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per reader (default 3)")
    args = ap.parse_args(argv)

    run = bench_run(args.minutes)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "bench.mcap"
        t = time.perf_counter()
        ingest.write(run, path)
        t_write = time.perf_counter() - t
        n_fields = len(run.names)
        print(f"log: {args.minutes:g} min at {RATE:g} Hz, {len(FIELDS)} topics, {n_fields} fields, "
              f"{len(run) * len(FIELDS)} messages, {path.stat().st_size / 1e6:.1f} MB (written in {t_write:.1f} s)")
        import orjson

        ta, frames = median_time(lambda: mcap_library_frames(path), args.repeats)
        tc, frames_o = median_time(lambda: mcap_library_frames(path, orjson.loads), args.repeats)
        tb, got = median_time(lambda: ingest.read(path), args.repeats)
        assert all(frames[k].equals(frames_o[k]) for k in frames), "json and orjson decode differently"
        ref = frames_to_run(frames)
        assert ref.names == got.names, "different channels"
        assert np.array_equal(ref.t, got.t), "different time base"
        for n in ref.names:
            assert np.array_equal(ref[n], got[n]), f"{n}: values differ"
        # and the raw values themselves, before any resampling
        raw = ingest.read_raw(path)[0].signals
        for topic, df in frames.items():
            for col in df.columns[1:]:
                assert np.array_equal(raw[f"{topic.lstrip('/')}.{col}"].v, df[col].to_numpy(float)), col
    print(f"(a) mcap iter_decoded_messages + json + DataFrames:   median {ta:.3f} s")
    print(f"(c) mcap iter_decoded_messages + orjson + DataFrames: median {tc:.3f} s")
    print(f"(b) hevval.ingest.read:                               median {tb:.3f} s")
    print(f"ratio (a)/(b): {ta / tb:.1f}x, (c)/(b): {tc / tb:.1f}x   values identical: yes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
