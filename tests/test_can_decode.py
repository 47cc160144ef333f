"""The vectorised decoder against cantools ``decode_message``, signal by signal."""

from __future__ import annotations

import collections

import cantools
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _cangen import POWERTRAIN_DBC, random_frames, write_candump
from hevval.ingest import can as canmod
from hevval.ingest import candecode
from hevval.ingest.candecode import Frames


def _reference(db, t, ids, data, lengths):
    """cantools, one frame at a time: source name -> (times, values)."""
    ref = collections.defaultdict(lambda: ([], []))
    for ti, i, d, n in zip(t.tolist(), ids.tolist(), data, lengths.tolist()):
        m = db.get_message_by_frame_id(int(i))
        for k, v in m.decode(bytes(d[:n]), decode_choices=False).items():
            ref[f"{m.name}.{k}"][0].append(ti)
            ref[f"{m.name}.{k}"][1].append(v)
    return ref


@pytest.fixture(scope="module")
def powertrain(tmp_path_factory):
    d = tmp_path_factory.mktemp("pt")
    dbc = d / "powertrain.dbc"
    dbc.write_text(POWERTRAIN_DBC)
    t, ids, data, lengths = random_frames(20_000, seed=1)
    log = d / "pt.log"
    write_candump(log, t, ids, data, lengths)
    return dbc, log, (t, ids, data, lengths)


def test_powertrain_every_signal_equals_cantools(powertrain):
    dbc, log, (t, ids, data, lengths) = powertrain
    db = cantools.database.load_file(dbc)
    raw = canmod.read_raw(log, dbc=dbc)
    ref = _reference(db, t, ids, data, lengths)
    n_signals = sum(len(m.signals) for m in db.messages)
    assert n_signals >= 40 and len(ref) == n_signals
    assert set(raw.signals) == set(ref)
    for name, (rt, rv) in ref.items():
        s = raw.signals[name]
        np.testing.assert_array_equal(s.v, np.array(rv, dtype=float), err_msg=name)
        # candump keeps microseconds: times agree to well below one
        np.testing.assert_allclose(s.t + raw.start_time, rt, rtol=0, atol=1e-6, err_msg=name)
    # value tables -> discrete (hold on resampling); plain physical signals continuous
    assert raw.signals["TCU_Status.GearActual"].kind == "discrete"
    assert raw.signals["BMS_Cells.CellMux"].kind == "discrete"
    assert raw.signals["ECU_Status.EngSpeed"].kind is None
    assert raw.extra["units"]["ECU_Status.EngSpeed"] == "rpm"
    assert raw.extra["decode_errors"] == {} and raw.extra["unknown_ids"] == {}


def test_multiplexed_signals_only_from_their_frames(powertrain):
    dbc, log, (t, ids, data, lengths) = powertrain
    raw = canmod.read_raw(log, dbc=dbc)
    sel = ids == 260
    mux = data[sel, 0]
    assert raw.signals["BMS_Cells.CellVoltMin"].t.size == int((mux == 0).sum())
    assert raw.signals["BMS_Cells.CellTempMax"].t.size == int((mux == 1).sum())
    assert raw.signals["BMS_Cells.Balancing"].t.size == int((mux == 2).sum())


def _frames(payloads: np.ndarray, frame_id: int, ext=False, t=None) -> Frames:
    n = payloads.shape[0]
    t = np.arange(n) * 0.01 if t is None else t
    return Frames(t, np.full(n, frame_id), np.full(n, ext), np.zeros(n), np.full(n, payloads.shape[1]),
                  payloads, ["can0"])


def _dbcset(tmp_path, text: str, name="x.dbc", **kw):
    p = tmp_path / name
    p.write_text(text)
    return candecode.load_dbcs(p, **kw)


@st.composite
def layouts(draw):
    """A message (8 bytes or a 64-byte CAN FD frame) with up to 4 random signals."""
    nbytes = draw(st.sampled_from([8, 64]))
    sigs = []
    used: set[tuple[int, int]] = set()  # (byte, bit) already taken: cantools rejects overlaps
    for k in range(draw(st.integers(1, 4))):
        length = draw(st.integers(1, 64))
        order = draw(st.sampled_from(["@1", "@0"]))
        pos = draw(st.integers(0, nbytes * 8 - length))
        if order == "@1":
            start = pos  # Intel: LSB bit
            bits = {((pos + j) // 8, (pos + j) % 8) for j in range(length)}
        else:  # Motorola: start is the MSB, in sawtooth numbering
            start = (pos // 8) * 8 + 7 - pos % 8
            bits = {((pos + j) // 8, 7 - (pos + j) % 8) for j in range(length)}
        if bits & used:
            continue
        used |= bits
        signed = draw(st.booleans()) and length > 1
        scale = draw(st.sampled_from(["1", "0.1", "0.125", "-0.5", "3"]))
        offset = draw(st.sampled_from(["0", "-40", "12.5"]))
        sigs.append(f" SG_ S{k} : {start}|{length}{order}{'-' if signed else '+'} ({scale},{offset}) [0|0] \"\" X\n")
    dbc = f'VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_: X\n\nBO_ 291 M: {nbytes} X\n' + "".join(sigs)
    return dbc, nbytes


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(layout=layouts(), seed=st.integers(0, 2**32 - 1))
def test_random_layouts_equal_cantools(tmp_path, layout, seed):
    text, nbytes = layout
    dbcs = _dbcset(tmp_path, text)
    db = cantools.database.load_string(text, database_format="dbc", strict=False)
    payloads = np.random.default_rng(seed).integers(0, 256, size=(16, nbytes), dtype=np.uint8)
    payloads[0] = 0xFF  # extremes: all ones (most negative signed values) and all zeros
    payloads[1] = 0
    res = candecode.decode(_frames(payloads, 291), dbcs)
    r = res.messages[("can0", "M")]
    for sig in db.messages[0].signals:
        want = [db.decode_message(291, bytes(p), decode_choices=False)[sig.name] for p in payloads]
        np.testing.assert_array_equal(r.signals[sig.name].v, np.array(want, dtype=float), err_msg=text)


def test_float_signals(tmp_path):
    text = ('VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_: X\n\nBO_ 300 F: 16 X\n'
            ' SG_ F32 : 0|32@1- (1,0) [0|0] "" X\n SG_ F64 : 39|64@0- (2,1) [0|0] "" X\n\n'
            'SIG_VALTYPE_ 300 F32 : 1;\nSIG_VALTYPE_ 300 F64 : 2;\n')
    dbcs = _dbcset(tmp_path, text)
    db = cantools.database.load_string(text, database_format="dbc")
    vals = [db.encode_message(300, {"F32": v, "F64": w}) for v, w in [(1.5, -2.25), (-3.0e5, 1e-3), (0.0, 7.0)]]
    payloads = np.array([list(v) for v in vals], dtype=np.uint8)
    r = candecode.decode(_frames(payloads, 300), dbcs).messages[("can0", "F")]
    for name in ("F32", "F64"):
        want = [db.decode_message(300, v, decode_choices=False)[name] for v in vals]
        np.testing.assert_array_equal(r.signals[name].v, want)


def test_short_frames_and_bad_multiplexer_are_counted(tmp_path, powertrain):
    dbc = powertrain[0]
    dbcs = candecode.load_dbcs(dbc)
    payloads = np.zeros((6, 8), dtype=np.uint8)
    payloads[:, 0] = [0, 1, 2, 7, 9, 0]  # 7 and 9: no such multiplexer value
    f = _frames(payloads, 260)
    f.length[5] = 5  # a truncated frame
    r = candecode.decode(f, dbcs).messages[("can0", "BMS_Cells")]
    assert r.frames == 6 and r.decoded == 3
    assert r.errors == {"multiplexer value not in DBC": 2, "frame shorter than DBC length 8 (got 5)": 1}
    assert r.signals["CellVoltMin"].t.tolist() == [0.0]


J1939_DBC = '''VERSION ""

NS_ :

BS_:

BU_: X

BO_ 2364540158 EEC1: 8 X
 SG_ EngSpeed : 24|16@1+ (0.125,0) [0|8031.875] "rpm" X

BO_ 2348810494 TSC1: 8 X
 SG_ ReqSpeed : 8|16@1+ (0.125,0) [0|8031.875] "rpm" X

BO_ 2566834942 DM1: 20 X
 SG_ Lamp : 0|8@1+ (1,0) [0|255] "" X
 SG_ Tail : 144|16@1+ (0.5,0) [0|32767] "" X

BA_DEF_  "ProtocolType" STRING ;
BA_DEF_DEF_  "ProtocolType" "";
BA_ "ProtocolType" "J1939";
'''


def test_j1939_matches_pgn_across_priority_and_source(tmp_path):
    dbcs = _dbcset(tmp_path, J1939_DBC, "j.dbc")
    ids = [0x0CF00400, 0x18F00417, 0x0CF00421, 0x0C00AB03, 0x0C001203]  # EEC1 x3, TSC1 to two destinations
    payloads = np.zeros((5, 8), dtype=np.uint8)
    payloads[:, 4] = [0x10, 0x20, 0x30, 0x00, 0x00]  # EngSpeed high byte
    payloads[:, 1] = [0, 0, 0, 0x50, 0x60]
    f = Frames(np.arange(5.0), ids, np.ones(5), np.zeros(5), np.full(5, 8), payloads, ["can0"])
    res = candecode.decode(f, dbcs)
    assert res.messages[("can0", "EEC1")].signals["EngSpeed"].v.tolist() == [0x1000 / 8, 0x2000 / 8, 0x3000 / 8]
    assert res.messages[("can0", "TSC1")].signals["ReqSpeed"].v.tolist() == [0x50 / 8, 0x60 / 8]
    filt = candecode.decode(f, dbcs, source_addresses=[0x00])
    assert filt.messages[("can0", "EEC1")].signals["EngSpeed"].v.tolist() == [0x1000 / 8]
    assert filt.filtered == 4
    assert candecode.j1939_pgn(0x18FEF100) == 0xFEF1 and candecode.j1939_pgn(0x0C00AB03) == 0x0000


def _bam(sa: int, pgn: int, payload: bytes, t0: float, drop=None):
    """TP.CM BAM + TP.DT frames carrying ``payload`` from ``sa``."""
    npk = -(-len(payload) // 7)
    cm = bytes([32, len(payload) & 0xFF, len(payload) >> 8, npk, 0xFF, pgn & 0xFF, (pgn >> 8) & 0xFF, pgn >> 16])
    rows = [(t0, (7 << 26) | (0xECFF << 8) | sa, cm)]
    for k in range(npk):
        if k == drop:
            continue
        chunk = payload[7 * k:7 * k + 7].ljust(7, b"\xff")
        rows.append((t0 + 0.05 * (k + 1), (7 << 26) | (0xEBFF << 8) | sa, bytes([k + 1]) + chunk))
    return rows


def test_tp_bam_reassembly(tmp_path):
    dbcs = _dbcset(tmp_path, J1939_DBC, "j.dbc")
    p1 = bytes(range(1, 21))
    p2 = bytes([9] * 18) + bytes([0x34, 0x12])
    rows = _bam(0x00, 0xFECA, p1, 0.0) + _bam(0x03, 0xFECA, p2, 0.01) + _bam(0x00, 0xFECA, p1, 1.0, drop=1)
    rows.sort(key=lambda r: r[0])
    data = np.array([list(r[2]) for r in rows], dtype=np.uint8)
    f = Frames([r[0] for r in rows], [r[1] for r in rows], np.ones(len(rows)), np.zeros(len(rows)),
               np.full(len(rows), 8), data, ["can0"])
    res = candecode.decode(f, dbcs)
    r = res.messages[("can0", "DM1")]
    db = cantools.database.load_string(J1939_DBC, database_format="dbc")
    want = [db.decode_message("DM1", p, decode_choices=False) for p in (p1, p2)]
    assert r.signals["Lamp"].v.tolist() == [w["Lamp"] for w in want]
    assert r.signals["Tail"].v.tolist() == [w["Tail"] for w in want] == [(20 << 8 | 19) * 0.5, 0x1234 * 0.5]
    assert res.transport["bam_complete"] == 2 and res.transport["bam_incomplete"] == 1
    assert res.unknown_ids == {}


def test_several_buses_get_prefixed_names(tmp_path, powertrain):
    dbc = powertrain[0]
    payloads = np.zeros((4, 8), dtype=np.uint8)
    payloads[:, 1] = [1, 2, 3, 4]
    f = Frames(np.arange(4.0), [263, 263, 263, 264], np.zeros(4), [0, 1, 0, 1], [8, 8, 8, 4], payloads,
               ["can0", "can1"])
    raw = canmod.rawlog_from_frames(tmp_path / "x.log", f, None, dbc, "test")
    assert "can0:Vehicle_Dyn.VehSpeed" in raw.signals and "can1:Vehicle_Dyn.VehSpeed" in raw.signals
    assert "Vehicle_Dyn.VehSpeed" not in raw.signals
    assert raw.signals["can1:Vehicle_Dyn.VehSpeed"].v.tolist() == [512 * 0.01]
    assert "Driver_Input.AccelPedal" in raw.signals  # one bus only: bare name


def test_duplicate_timestamps_keep_last(tmp_path, powertrain):
    dbcs = candecode.load_dbcs(powertrain[0])
    payloads = np.zeros((3, 8), dtype=np.uint8)
    payloads[:, 0] = [1, 2, 3]
    r = candecode.decode(_frames(payloads, 263, t=np.array([0.0, 0.0, 0.1])), dbcs).messages[("can0", "Vehicle_Dyn")]
    assert r.signals["VehSpeed"].v.tolist() == [0.02, 0.03] and r.duplicates == 1


def test_unaligned_64_bit_signals_span_nine_bytes(tmp_path):
    text = ('VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_: X\n\nBO_ 301 W: 32 X\n'
            ' SG_ LE : 3|64@1+ (1,0) [0|0] "" X\n'      # Intel bits 3..66: bytes 0..8
            ' SG_ BE : 82|64@0- (1,0) [0|0] "" X\n'     # Motorola MSB at byte 10 bit 2: bytes 10..18
            ' SG_ BS : 159|63@0- (0.5,0) [0|0] "" X\n')  # Motorola, byte aligned, 63 bits, float scale
    dbcs = _dbcset(tmp_path, text)
    db = cantools.database.load_string(text, database_format="dbc")
    payloads = np.random.default_rng(9).integers(0, 256, size=(50, 32), dtype=np.uint8)
    payloads[0] = 0xFF
    r = candecode.decode(_frames(payloads, 301), dbcs).messages[("can0", "W")]
    for name in ("LE", "BE", "BS"):
        want = [db.decode_message(301, bytes(p), decode_choices=False)[name] for p in payloads]
        np.testing.assert_array_equal(r.signals[name].v, np.array(want, dtype=float), err_msg=name)
