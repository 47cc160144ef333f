"""The real OBD2 and J1939 CANedge logs decoded by hevval agree with cantools
decoding every frame on its own (values exactly, absolute times with rtol=0)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hevval import ingest
from hevval.ingest import mdf

DATA = Path(__file__).parent / "data" / "css-canedge"
CASES = {
    "obd2": (DATA / "obd2-car" / "7512BE4D_00000427_00000001.MF4",
             DATA / "obd2-car" / "obd2_mode01_subset_handwritten.dbc"),
    "j1939": (DATA / "j1939-truck-idle" / "11111111_00000012_00000001.MF4",
              DATA / "j1939-truck-idle" / "j1939_subset_handwritten.dbc"),
}


def _pgn(frame_id: int) -> int:
    """J1939-21: PDU1 (PF < 240) groups drop the destination address."""
    pf, ps = (frame_id >> 16) & 0xFF, (frame_id >> 8) & 0xFF
    dp = (frame_id >> 24) & 0x3
    return (dp << 16) | (pf << 8) | (0 if pf < 240 else ps)


def _cantools_per_frame(frames, dbc) -> dict[tuple[str, str, str], tuple[list, list]]:
    """(bus, message, signal) -> (times, values) with cantools, one frame at a time."""
    import cantools

    db = cantools.database.load_file(dbc, strict=False)
    by_id = {(m.frame_id, m.is_extended_frame): m for m in db.messages}
    by_pgn = {_pgn(m.frame_id): m for m in db.messages if m.is_extended_frame}
    out: dict = {}
    for i in range(len(frames)):
        fid, ext = int(frames.id[i]), bool(frames.ext[i])
        m = by_pgn.get(_pgn(fid)) if ext else by_id.get((fid, False))
        if m is None:
            continue
        try:
            d = m.decode(bytes(frames.data[i, :frames.length[i]]), decode_choices=False)
        except Exception:  # PIDs the DBC lacks, short frames: failures, counted by hevval
            continue
        bus = frames.buses[frames.bus[i]]
        for k, v in d.items():
            ts, vs = out.setdefault((bus, m.name, k), ([], []))
            if ts and ts[-1] == frames.t[i]:  # hevval keeps the last of equal stamps
                ts.pop(), vs.pop()
            ts.append(float(frames.t[i]))
            vs.append(float(v))
    return out


@pytest.mark.parametrize("case", sorted(CASES))
def test_real_log_agrees_with_cantools_frame_by_frame(case):
    log, dbc = CASES[case]
    frames, _ = mdf.read_frames(log)
    frames = frames.sorted()
    ref = _cantools_per_frame(frames, dbc)
    raw, _ = ingest.read_raw(log, dbc=dbc)
    bus_of = {}  # message -> buses it was decoded on ("bus:name" keys)
    for k in raw.extra["messages"]:
        b, _, name = k.partition(":")
        bus_of.setdefault(name, []).append(b)
    got = {}
    for key, s in raw.signals.items():
        bus, _, rest = key.rpartition(":")  # the bus prefix is there only for a message on several buses
        msg, _, sig = rest.partition(".")
        got[(bus or bus_of[msg][0], msg, sig)] = s
    assert sorted(got) == sorted(ref)
    n = 0
    for key, (t, v) in ref.items():
        s = got[key]
        np.testing.assert_array_equal(s.v, v, err_msg=str(key))
        np.testing.assert_allclose(s.t + raw.start_time, np.array(t) + raw.start_time, rtol=0, atol=0)
        n += len(v)
    assert n > 10_000
