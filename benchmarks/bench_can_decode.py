"""Benchmark: decoding a candump log of 1 million frames with a realistic powertrain DBC.

The DBC (tests/_cangen.py) has 10 messages and 43 signals in both byte orders,
signed and scaled signals, value tables and one multiplexed message.

Compared, like for like (file -> one array of values per signal):

(a) baseline: python-can's ``LogReader`` + cantools ``db.decode_message`` per
    frame, values appended to per-signal lists, then made arrays;
(b) hevval: ``hevval.ingest.can.read_raw`` (numba candump parser + vectorised
    decoder), which returns exactly those per-signal arrays (times and values).

Also reported: (b') hevval all the way to the canonical 20 Hz ``Run`` (every
signal mapped, resampled), and the decode step alone (frames already in
memory: cantools per frame vs ``candecode.decode``).

The baseline is too slow to run on 1 M frames in a benchmark that should
finish in about a minute, so it runs on the first SUBSET frames and its time
is extrapolated linearly (it is a per-frame loop, so linear is fair); this is
printed with the numbers.  Values are checked identical between (a) and (b)
on every signal of that subset.

ISO-TP case (issue 9): 10 % of the frames replaced by UDS polling of a BMS
(0x7E4 -> 0x7EC, 62-byte responses to DID 0x0101: a first frame and 8
consecutive frames each); ``candecode.decode`` timed on the same frames with
reassembly off (the 0x7EC frames then fail as too short) and on; the ratio
(target <= 1.20) is printed.  The reassembled values are checked against
cantools on the payloads.

Run:  python benchmarks/bench_can_decode.py [--frames 1000000] [--subset 100000] [--repeat 3]
      python benchmarks/bench_can_decode.py --isotp-only [--frames 1000000]
"""

from __future__ import annotations

import argparse
import collections
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from _cangen import POWERTRAIN_DBC, random_frames, write_candump  # noqa: E402


def _median_time(fn, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def baseline_file(log: Path, db) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(a): python-can reader + cantools per frame."""
    import can

    acc = collections.defaultdict(lambda: ([], []))
    for msg in can.LogReader(str(log)):
        m = db.get_message_by_frame_id(msg.arbitration_id)
        for k, v in m.decode(msg.data, decode_choices=False).items():
            ts, vs = acc[f"{m.name}.{k}"]
            ts.append(msg.timestamp)
            vs.append(v)
    return {k: (np.array(t), np.array(v, dtype=float)) for k, (t, v) in acc.items()}


def baseline_decode(frames: list[tuple[int, bytes]], db) -> dict[str, np.ndarray]:
    """Decode step alone, per frame with cantools."""
    acc = collections.defaultdict(list)
    for fid, data in frames:
        m = db.get_message_by_frame_id(fid)
        for k, v in m.decode(data, decode_choices=False).items():
            acc[f"{m.name}.{k}"].append(v)
    return {k: np.array(v, dtype=float) for k, v in acc.items()}


BMS_UDS_DBC = (ROOT / "tests" / "data" / "css-canedge" / "kia-ev6-uds" / "kia_ev6_bms_uds_handwritten.dbc")


def with_uds(t, ids, data, lengths, share: float = 0.10, seed: int = 7):
    """The frames with ``share`` of them replaced by 9-frame UDS responses (and
    the bytes of each response, for checking)."""
    rng = np.random.default_rng(seed)
    n = t.size
    n_resp = int(n * share) // 9
    starts = np.sort(rng.choice(np.arange(0, n - 9, 9), n_resp, replace=False))
    ids, data, lengths = ids.copy(), data.copy(), lengths.copy()
    payloads = []
    for s0 in starts.tolist():
        p = bytes([0x62, 0x01, 0x01]) + rng.integers(0, 256, 59, dtype=np.uint8).tobytes()
        rows = [bytes([0x10, 62]) + p[:6]] + [bytes([0x20 | (k + 1) & 0xF]) + p[6 + 7 * k:13 + 7 * k] for k in range(8)]
        for j, r in enumerate(rows):
            ids[s0 + j] = 0x7EC
            data[s0 + j, :8] = np.frombuffer(r, dtype=np.uint8)
            lengths[s0 + j] = 8
        payloads.append((float(t[s0]), p))
    return ids, data, lengths, payloads


def bench_isotp(n_frames: int, repeat: int) -> float:
    """Decode time with and without ISO-TP reassembly when 10 % of frames are UDS responses."""
    import cantools

    from hevval.ingest import candecode, isotp

    with tempfile.TemporaryDirectory() as d:
        dbc = Path(d) / "pt_uds.dbc"
        dbc.write_text(POWERTRAIN_DBC + "\n" + BMS_UDS_DBC.read_text().split("BU_: BMS", 1)[1])
        t, ids, data, lengths = random_frames(n_frames, seed=42)
        ids, data, lengths, payloads = with_uds(t, ids, data, lengths)
        frames = candecode.Frames(t, ids, np.zeros(t.size, bool), np.zeros(t.size, np.int16), lengths, data)
        dbcs = candecode.load_dbcs(dbc)
        pairs = isotp.pairs_for(dbcs)
        assert (0x7EC, False) in pairs
        plain = candecode.Frames(t[ids != 0x7EC], ids[ids != 0x7EC], np.zeros(int((ids != 0x7EC).sum()), bool),
                                 np.zeros(int((ids != 0x7EC).sum()), np.int16), lengths[ids != 0x7EC],
                                 data[ids != 0x7EC])
        candecode.decode(frames, dbcs, isotp=pairs)  # warm-up (numba cache)
        t_plain, _ = _median_time(lambda: candecode.decode(plain, dbcs), repeat)
        t_off, _ = _median_time(lambda: candecode.decode(frames, dbcs), repeat)
        t_on, res = _median_time(lambda: candecode.decode(frames, dbcs, isotp=pairs), repeat)
        db = cantools.database.load_file(dbc, strict=False)
        msg = db.get_message_by_name("BMS_UDS_Response_7EC")
        r = res.messages[("can0", "BMS_UDS_Response_7EC")]
        ref = [msg.decode(p, decode_choices=False) for _, p in payloads]
        for name in ("SOC_BMS", "BatteryCurrent", "BatteryDCVoltage"):
            assert np.array_equal(r.signals[name].v, [x[name] for x in ref]), name
        assert np.array_equal(r.t, [tt for tt, _ in payloads])
    n_diag = int((ids == 0x7EC).sum())
    ratio = t_on / t_off
    print(f"ISO-TP case: {n_frames} frames, {n_diag} of them ({n_diag / n_frames:.0%}) in {len(payloads)} "
          f"UDS responses of 9 frames; median of {repeat}")
    print(f"  decode, reassembly off (0x7EC frames fail as short) : {t_off:8.3f} s")
    print(f"  decode, reassembly on                              : {t_on:8.3f} s   ratio {ratio:.2f} (target <= 1.20)")
    print(f"  (decode of the frames without the UDS traffic       : {t_plain:8.3f} s)")
    print(f"  reassembled values equal cantools on all {len(payloads)} payloads")
    return ratio


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--subset", type=int, default=100_000, help="frames for the (extrapolated) baseline")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--isotp-only", action="store_true", help="run only the ISO-TP case")
    args = ap.parse_args(argv)
    if args.isotp_only:
        return 0 if bench_isotp(args.frames, args.repeat) <= 1.20 else 1

    import cantools

    from hevval.ingest import can as hcan
    from hevval.ingest import candecode, mapping, read
    from hevval.ingest._canlog import read_frames

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        dbc = d / "powertrain.dbc"
        dbc.write_text(POWERTRAIN_DBC)
        db = cantools.database.load_file(dbc)
        n_sig = sum(len(m.signals) for m in db.messages)
        t0 = time.perf_counter()
        t, ids, data, lengths = random_frames(args.frames, seed=42)
        log = d / "bench.log"
        write_candump(log, t, ids, data, lengths)
        sub = d / "subset.log"
        k = min(args.subset, args.frames)
        write_candump(sub, t[:k], ids[:k], data[:k], lengths[:k])
        print(f"generated {args.frames} frames ({log.stat().st_size / 1e6:.0f} MB candump), "
              f"DBC {len(db.messages)} messages / {n_sig} signals, in {time.perf_counter() - t0:.1f} s")

        hcan.read_raw(sub, dbc=dbc)  # warm-up: numba compiles (or loads its cache) once

        # --- identical values on the subset ------------------------------------------------
        ref = baseline_file(sub, db)
        mine = hcan.read_raw(sub, dbc=dbc)
        assert set(ref) == set(mine.signals), "signal sets differ"
        for name, (rt, rv) in ref.items():
            s = mine.signals[name]
            assert np.array_equal(s.v, rv), f"values differ: {name}"
            assert np.allclose(s.t + mine.start_time, rt, rtol=0, atol=1e-6), f"times differ: {name}"
        print(f"values identical on all {len(ref)} signals of the first {k} frames")

        # --- file -> per-signal arrays -------------------------------------------------------
        base_sub, _ = _median_time(lambda: baseline_file(sub, db), args.repeat)
        base_full = base_sub * args.frames / k
        h_file, raw = _median_time(lambda: hcan.read_raw(log, dbc=dbc), args.repeat)
        assert sum(s.t.size for s in raw.signals.values()) > 0

        # --- file -> canonical Run (every signal mapped, 20 Hz) ---------------------------------
        chans = {f"bench.{name.replace('.', '_')}": {"source": name} for name in raw.signals}
        mp = mapping.from_dict({"channels": chans})
        h_run, run = _median_time(lambda: read(log, mapping=mp, dbc=dbc, rate=20.0), args.repeat)

        # --- decode step alone ----------------------------------------------------------------
        frames, _ = read_frames(log)
        dbcs = candecode.load_dbcs(dbc)
        pairs = [(int(i), bytes(dd[:n])) for i, dd, n in zip(ids[:k].tolist(), data[:k], lengths[:k].tolist())]
        bdec_sub, bvals = _median_time(lambda: baseline_decode(pairs, db), args.repeat)
        bdec_full = bdec_sub * args.frames / k
        h_dec, res = _median_time(lambda: candecode.decode(frames, dbcs), args.repeat)
        sub_frames = candecode.Frames(frames.t[:k], frames.id[:k], frames.ext[:k], frames.bus[:k],
                                      frames.length[:k], frames.data[:k], frames.buses)
        sres = candecode.decode(sub_frames, dbcs)
        for (bus, mname), r in sres.messages.items():
            for sname, s in r.signals.items():
                assert np.array_equal(s.v, bvals[f"{mname}.{sname}"]), f"decode step differs: {mname}.{sname}"

    M = args.frames / 1e6
    print()
    print(f"median of {args.repeat} runs, {args.frames} frames "
          f"(baseline timed on {k} frames, extrapolated x{args.frames / k:g})")
    print(f"  file -> signal arrays  baseline python-can + cantools : {base_full:8.2f} s  ({base_sub:.2f} s measured)")
    print(f"                         hevval read_raw                 : {h_file:8.2f} s   ratio {base_full / h_file:6.1f}x")
    print(f"  file -> canonical Run  hevval read (map + resample)    : {h_run:8.2f} s   ratio {base_full / h_run:6.1f}x "
          f"({len(run.names)} channels x {len(run)} samples)")
    print(f"  decode step alone      cantools per frame              : {bdec_full:8.2f} s  ({bdec_sub:.2f} s measured)")
    print(f"                         hevval candecode.decode         : {h_dec:8.2f} s   ratio {bdec_full / h_dec:6.1f}x")
    print(f"  per million frames: hevval {h_file / M:.2f} s, baseline {base_full / M:.2f} s")
    ok = base_full / h_run >= 10
    print("PASS: >= 10x faster to the canonical run" if ok else "FAIL: less than 10x faster")
    print()
    ok_tp = bench_isotp(args.frames, args.repeat) <= 1.20
    return 0 if ok and ok_tp else 1


if __name__ == "__main__":
    raise SystemExit(main())
