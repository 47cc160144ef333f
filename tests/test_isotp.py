"""ISO-TP reassembly (hevval/ingest/isotp.py): each frame type, sequence wrap,
the CAN FD escapes, broken responses, a split/reassemble property, and the
real Kia EV6 UDS log against can-isotp's reassembly + cantools."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from typer.testing import CliRunner

from hevval import ingest
from hevval.cli import app
from hevval.ingest import isotp, mdf, _canlog
from hevval.ingest.candecode import Frames

EV6 = Path(__file__).parent / "data" / "css-canedge" / "kia-ev6-uds"
EV6_MF4 = EV6 / "2F6913DB_00001089_00000001-63BEF5CD.MF4"
EV6_LOG = EV6 / "2F6913DB_00001089_00000001-63BEF5CD.candump.log"
EV6_DBC = EV6 / "kia_ev6_bms_uds_handwritten.dbc"


# ----------------------------------------------------------------------------- a segmenter written for the tests
def segment(payload: bytes, fd: bool = False, pad: int = 0xAA) -> list[bytes]:
    """ISO 15765-2 sender side: SF, or FF + CFs (SN 1..F, 0, 1 ...), padded to 8 (64 on FD) bytes."""
    size = 64 if fd else 8
    n = len(payload)
    if n <= size - 1 - (1 if fd and n > 7 else 0):
        head = bytes([n]) if n <= 7 else bytes([0, n])
        return [(head + payload).ljust(size, bytes([pad]))]
    head = bytes([0x10 | n >> 8, n & 0xFF]) if n <= 4095 else bytes([0x10, 0]) + n.to_bytes(4, "big")
    first = head + payload[:size - len(head)]
    out, rest, sn = [first], payload[size - len(head):], 1
    while rest:
        out.append((bytes([0x20 | sn]) + rest[:size - 1]).ljust(size, bytes([pad])))
        rest, sn = rest[size - 1:], (sn + 1) & 0xF
    return out


def frames_of(rows: list[bytes], t0: float = 0.0, dt: float = 0.001) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    w = max((len(r) for r in rows), default=8)
    data = np.zeros((len(rows), w), dtype=np.uint8)
    for i, r in enumerate(rows):
        data[i, :len(r)] = np.frombuffer(r, dtype=np.uint8)
    return t0 + dt * np.arange(len(rows)), data, np.array([len(r) for r in rows])


def run(rows: list[bytes], maxlen: int = 4095):
    _, data, length = frames_of(rows)
    r = isotp.reassemble(np.zeros(len(rows), np.int64), data, length, np.array([maxlen]))
    got = [r.payload(i) for i in range(r.first.size)]
    return r.first, got, dict(zip(isotp.COUNTERS, r.counts[0].tolist()))


# ----------------------------------------------------------------------------- frame types
def test_single_frame_padding_ignored():
    first, got, c = run([bytes.fromhex("0441 0D 3C 00 AAAAAA".replace(" ", ""))])
    assert got == [bytes.fromhex("410D3C00")] and first.tolist() == [0] and c["responses"] == 1


def test_first_frame_and_consecutive_frames_wrap_after_0xF():
    payload = bytes(range(256)) * 1 + bytes(44)  # 300 bytes: FF + 43 CFs, SN runs 1..F, 0..F, 0..
    rows = segment(payload)
    assert [r[0] for r in rows[15:18]] == [0x2F, 0x20, 0x21]
    first, got, c = run(rows)
    assert got == [payload] and first.tolist() == [0]  # stamped at the first frame
    assert c["responses"] == 1 and c["seq_gap"] == 0


def test_can_fd_escapes_single_frame_and_32bit_first_frame():
    sf = segment(bytes(range(20)), fd=True)
    assert sf[0][:2] == bytes([0, 20]) and len(sf) == 1
    big = bytes(i % 251 for i in range(70000))  # > 4095: FF with the 32-bit length 0x00011170
    ff = segment(big, fd=True)
    assert ff[0][:6] == bytes([0x10, 0, 0, 0x01, 0x11, 0x70])
    _, got, c = run(sf + ff, maxlen=80000)
    assert got == [bytes(range(20)), big] and c["responses"] == 2


def test_flow_control_frames_are_skipped():
    payload = bytes(range(1, 30))
    rows = segment(payload)
    rows.insert(1, bytes.fromhex("3000000000000000"))  # FC (CTS) between FF and the CFs
    _, got, c = run(rows)
    assert got == [payload] and c["flow_control"] == 1


@pytest.mark.parametrize("case, expect", [
    ("cf_without_ff", {"responses": 1, "stray_cf": 2}),
    ("sequence_gap", {"responses": 1, "seq_gap": 1}),
    ("interrupted", {"responses": 1, "interrupted": 1}),
    ("cut_off", {"responses": 1, "cut_off": 1}),
    ("too_long", {"responses": 1, "too_long": 1}),
])
def test_broken_responses_drop_only_themselves(case, expect):
    good = bytes(range(1, 20))
    bad = bytes(range(100, 140))
    seg = segment(bad)
    rows = {"cf_without_ff": seg[1:3] + segment(good),
            "sequence_gap": seg[:2] + seg[3:] + segment(good),
            "interrupted": seg[:-1] + segment(good),
            "cut_off": segment(good) + seg[:-1],
            "too_long": seg + segment(good)}[case]
    _, got, c = run(rows, maxlen=len(bad) - 1 if case == "too_long" else 4095)
    assert got == [good]
    assert {k: v for k, v in c.items() if v} == expect


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(st.binary(min_size=1, max_size=200), min_size=1, max_size=8), st.data())
def test_split_reassemble_and_one_lost_frame_drops_exactly_one_response(payloads, data):
    """Reassembly inverts segmentation; one lost or one swapped frame drops exactly its response."""
    rows, owner = [], []
    for k, p in enumerate(payloads):
        seg = segment(p)
        rows += seg
        owner += [k] * len(seg)
    _, got, c = run(rows)
    assert got == payloads and c["responses"] == len(payloads)
    lost = data.draw(st.integers(0, len(rows) - 1))
    k = owner[lost]
    _, got, c = run(rows[:lost] + rows[lost + 1:])
    assert got == payloads[:k] + payloads[k + 1:]
    starts_lost = rows[lost][0] >> 4 in (0, 1)
    assert c["seq_gap"] + c["interrupted"] + c["cut_off"] == (0 if starts_lost else 1)
    assert c["stray_cf"] == (owner.count(k) - 1 if starts_lost else 0)
    # two consecutive frames of one response out of order: that response is dropped
    swaps = [i for i in range(len(rows) - 1) if owner[i] == owner[i + 1] and rows[i][0] >> 4 == 2]
    if swaps:
        i = data.draw(st.sampled_from(swaps))
        k = owner[i]
        _, got, c = run(rows[:i] + [rows[i + 1], rows[i]] + rows[i + 2:])
        assert got == payloads[:k] + payloads[k + 1:] and c["seq_gap"] == 1


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(st.tuples(st.integers(0, 2), st.binary(min_size=0, max_size=64)), max_size=60),
       st.lists(st.integers(0, 300), min_size=3, max_size=3))
def test_garbage_frames_never_overrun(frames, maxlen):
    """Random bytes on three streams: every response fits its stream's limit and
    was announced by a first frame; nothing is read or written out of bounds."""
    rows = [d for _, d in frames]
    _, data, length = frames_of(rows)
    stream = np.array([k for k, _ in frames], dtype=np.int64)
    r = isotp.reassemble(stream, data, length, np.array(maxlen))
    assert r.first.size <= sum(1 for d in rows if d and d[0] >> 4 <= 1)
    for i, f in enumerate(r.first.tolist()):
        assert rows[f][0] >> 4 in (0, 1) and r.length[i] <= maxlen[stream[f]]
    assert r.offset.size == 0 or (r.offset + r.length).max() <= r.flat.size


# ----------------------------------------------------------------------------- DBC-described payloads
NESTED_DBC = """VERSION ""
NS_ :
BS_:
BU_: ECU
BO_ 2025 Resp_7E9: 100 ECU
 SG_ Service M : 7|8@0+ (1,0) [0|255] "" Vector__XXX
 SG_ DID m98M : 15|16@0+ (1,0) [0|65535] "" Vector__XXX
 SG_ A m4660 : 31|16@0- (0.1,0) [-3276.8|3276.7] "A" Vector__XXX
 SG_ Far m4660 : 799|8@0+ (1,-40) [-40|215] "degC" Vector__XXX
 SG_ B m4661 : 24|8@1+ (0.5,0) [0|127.5] "%" Vector__XXX
 SG_ C m4661 : 399|8@0+ (1,0) [0|255] "" Vector__XXX
SG_MUL_VAL_ 2025 DID Service 98-98;
SG_MUL_VAL_ 2025 A DID 4660-4660;
SG_MUL_VAL_ 2025 Far DID 4660-4660;
SG_MUL_VAL_ 2025 B DID 4661-4661;
SG_MUL_VAL_ 2025 C DID 4661-4661;
"""


def _candump(path: Path, rows: list[tuple[float, int, bytes]]) -> Path:
    path.write_text("".join(f"({1700000000 + t:.6f}) can0 {fid:03X}#{d.hex().upper()}\n" for t, fid, d in rows))
    return path


def _payload(rng, did: int, n: int = 100) -> bytes:
    return bytes([0x62, did >> 8, did & 0xFF]) + rng.integers(0, 256, n - 3, dtype=np.uint8).tobytes()


def test_nested_multiplexed_100_byte_payload_decodes_as_cantools(tmp_path):
    """Service -> DID -> signals (extended multiplexing), a payload over 64 bytes,
    and a DID whose response is shorter than the DBC message."""
    import cantools

    dbc = tmp_path / "resp.dbc"
    dbc.write_text(NESTED_DBC)
    db = cantools.database.load_file(dbc, strict=False)
    rng = np.random.default_rng(7)
    rows, sent = [], []
    t = 0.0
    for k in range(20):
        # DID 0x1235 answers 30 bytes: shorter than the DBC message, whose length is the longest DID's
        p = _payload(rng, 0x1234) if k % 3 else _payload(rng, 0x1235, 30 if k % 2 else 60)
        rows.append((t, 0x7E1, bytes.fromhex("0322123400000000")))
        for j, f in enumerate(segment(p)):
            rows.append((t + 0.01 + 0.001 * j, 0x7E9, f))
        sent.append((t + 0.01, p))
        t += 0.5
    log = _candump(tmp_path / "diag.log", rows)
    raw, _ = ingest.read_raw(log, dbc=dbc)  # the default pair 0x7E1 -> 0x7E9 (DBC message of 100 bytes)
    for name in ("A", "Far", "B", "C"):  # C (byte 49) is beyond the 30-byte answers: absent there
        ref = [(tt, db.decode_message(0x7E9, p, decode_choices=False, allow_truncated=True)) for tt, p in sent]
        ref = [(tt, d[name]) for tt, d in ref if name in d]
        s = raw.signals[f"Resp_7E9.{name}"]
        np.testing.assert_array_equal(s.v, [v for _, v in ref])
        np.testing.assert_allclose(s.t + raw.start_time, [1700000000 + tt for tt, _ in ref], rtol=0, atol=2e-6)
    assert raw.extra["isotp"]["can0:0x7E1->0x7E9"]["dids"] == {"0x62 0x1234": 13, "0x62 0x1235": 7}
    assert raw.extra["decode_errors"] == {}


def test_pairs_from_dbc_attribute_and_from_mapping(tmp_path):
    # response at 0x6A8, outside the default range: found only when marked or declared
    text = NESTED_DBC.replace("2025", str(0x6A8)).replace("Resp_7E9", "Resp_6A8")
    marked = text + ('BA_DEF_ BO_ "DiagResponse" ENUM "No","Yes";\nBA_DEF_DEF_ "DiagResponse" "No";\n'
                     f'BA_ "DiagResponse" BO_ {0x6A8} 1;\n')
    rng = np.random.default_rng(1)
    p = _payload(rng, 0x1234)
    rows = [(0.1 * j, 0x6A8, f) for j, f in enumerate(segment(p) + segment(p))]
    log = _candump(tmp_path / "d.log", rows)
    (tmp_path / "plain.dbc").write_text(text)
    (tmp_path / "marked.dbc").write_text(marked)
    with pytest.raises(ingest.HevvalInputError, match="frame shorter than DBC length 100"):
        ingest.read_raw(log, dbc=tmp_path / "plain.dbc")  # frame by frame: not reassembled
    raw, _ = ingest.read_raw(log, dbc=tmp_path / "marked.dbc")
    assert raw.signals["Resp_6A8.A"].t.size == 2
    m = tmp_path / "m.toml"
    m.write_text('[can]\ndbc = ["plain.dbc"]\n[can.isotp]\npairs = [[0x6A0, 0x6A8]]\n'
                 '[channels]\n"battery.current" = { source = "Resp_6A8.A" }\n')
    raw, _ = ingest.read_raw(log, mapping=m)
    assert raw.extra["isotp"]["can0:0x6A0->0x6A8"]["responses"] == 2


# ----------------------------------------------------------------------------- the real EV6 log
def test_ev6_mf4_and_candump_decode_identically():
    a, _ = ingest.read_raw(EV6_MF4, dbc=EV6_DBC)
    b, _ = ingest.read_raw(EV6_LOG, dbc=EV6_DBC)
    assert sorted(a.signals) == sorted(b.signals)
    for k in a.signals:
        np.testing.assert_array_equal(a.signals[k].v, b.signals[k].v)
        # absolute times: the same stamps in both copies (rtol=0: a relative tolerance at POSIX times is ~100 s)
        np.testing.assert_allclose(a.signals[k].t + a.start_time, b.signals[k].t + b.start_time, rtol=0, atol=0)
    assert a.extra["isotp"] == b.extra["isotp"]
    pair = a.extra["isotp"]["can0:0x7E4->0x7EC"]
    assert pair["responses"] == 74 and pair["broken"] == 0
    assert pair["dids"] == {"0x62 0x0101": 24, "0x62 0x0102": 26, "0x62 0x0105": 24}


def _can_isotp_responses(frames: Frames, bus: str, rxid: int, txid: int) -> list[tuple[float, bytes]]:
    """Independent reassembly: can-isotp's receiver, fed the response ID's frames one by one;
    each payload stamped at the last SF/FF fed before it completed."""
    import isotp as can_isotp
    from isotp import protocol

    queue: list = []
    addr = can_isotp.Address(can_isotp.AddressingMode.Normal_11bits, rxid=rxid, txid=txid)
    tl = protocol.TransportLayerLogic(rxfn=lambda timeout: queue.pop(0) if queue else None, txfn=lambda m: None,
                                      address=addr, params={"rx_consecutive_frame_timeout": 10**7})
    out, start = [], None
    labels = np.array(frames.buses)[frames.bus]
    for i in np.flatnonzero((frames.id == rxid) & (labels == bus)).tolist():
        data = bytes(frames.data[i, :frames.length[i]])
        if data[0] >> 4 in (0, 1):
            start = float(frames.t[i])
        queue.append(can_isotp.CanMessage(arbitration_id=rxid, data=data, dlc=len(data)))
        tl.process()
        while tl.available():
            out.append((start, bytes(tl.recv())))
    return out


@pytest.mark.parametrize("path, reader", [(EV6_MF4, mdf.read_frames), (EV6_LOG, _canlog.read_frames)])
def test_ev6_agrees_with_can_isotp_and_cantools(path, reader):
    import cantools

    db = cantools.database.load_file(EV6_DBC, strict=False)
    msg = db.get_message_by_name("BMS_UDS_Response_7EC")
    frames, _ = reader(path)
    responses = _can_isotp_responses(frames, "can0", 0x7EC, 0x7E4)
    assert len(responses) == 74
    ref = [(t, msg.decode(p, decode_choices=False)) for t, p in responses
           if p[:3] == b"\x62\x01\x01"]
    assert len(ref) == 24  # DID 0x0101 is polled 24 times in 125 s: every 5 s, one gap of 15 s
    raw, _ = ingest.read_raw(path, dbc=EV6_DBC)
    origin = raw.start_time if path.suffix == ".log" else 0.0  # candump times are POSIX, moved to 0
    for name in ("SOC_BMS", "BatteryCurrent", "BatteryDCVoltage"):
        s = raw.signals[f"BMS_UDS_Response_7EC.{name}"]
        np.testing.assert_array_equal(s.v, [d[name] for _, d in ref])
        np.testing.assert_array_equal(s.t + origin, [t for t, _ in ref])
    soc = raw.signals["BMS_UDS_Response_7EC.SOC_BMS"].v
    volt = raw.signals["BMS_UDS_Response_7EC.BatteryDCVoltage"].v
    assert 0 < soc.min() and soc.max() <= 100 and 500 < volt.min() and volt.max() < 850  # an 800 V EV
    # the byte positions and the sign (+ = discharge) together: the terminal voltage falls with
    # discharge current through the pack resistance, V = OCV - R I (eq. 8's R-int model); for
    # 192 cells of about 1 mOhm in series R is about 0.2 Ohm
    amps = raw.signals["BMS_UDS_Response_7EC.BatteryCurrent"].v
    slope = np.polyfit(amps, volt, 1)[0]
    assert np.corrcoef(amps, volt)[0, 1] < -0.9 and 0.1 < -slope < 0.4


def test_ev6_mapping_to_canonical_run():
    run = ingest.read(EV6_LOG, mapping=EV6 / "ev6.toml")
    assert run.names == ["battery.current", "battery.soc", "battery.voltage"]
    assert 0.5 < run["battery.soc"].min() and run["battery.soc"].max() <= 1.0  # % -> 1, from the DBC's unit
    assert 500 < run["battery.voltage"].min()


# ----------------------------------------------------------------------------- bad input through the CLI
DBC_7EC = EV6_DBC


@pytest.mark.parametrize("case, code, text", [
    ("flow_control_only", 2, "0 responses, 0 broken, 3 flow_control"),
    ("cf_without_ff", 2, "0 responses, 0 broken, 8 stray_cf"),
    ("sequence_gap", 0, "ISO-TP can0:0x7E4->0x7EC: 2 responses, 1 broken (seq_gap 1)"),
    ("interrupted", 0, "ISO-TP can0:0x7E4->0x7EC: 2 responses, 1 broken (interrupted 1)"),
    ("too_long", 0, "ISO-TP can0:0x7E4->0x7EC: 2 responses, 1 broken (too_long 1)"),
])
def test_broken_isotp_input_is_exit_2_or_one_counted_warning(tmp_path, case, code, text):
    good = segment(bytes.fromhex("620101") + bytes(range(59)))  # 62 bytes, as the DBC message
    # a first frame announcing 5000 bytes (the 32-bit escape): more than 12-bit ISO-TP and the DBC allow;
    # a response merely longer than the DBC message is decoded (tests/test_vendor_files.py)
    long = [bytes.fromhex("1000000013880000")]
    fc = [bytes.fromhex("3000000000000000")]
    rows = {"flow_control_only": fc * 3,
            "cf_without_ff": good[1:],
            "sequence_gap": good + good[:3] + good[4:] + good,
            "interrupted": good + good[:-1] + good,
            "too_long": good + long + good}[case]
    log = _candump(tmp_path / "in.log", [(0.01 * i, 0x7EC, r) for i, r in enumerate(rows)])
    before = log.read_bytes()
    out = tmp_path / "out.csv"
    res = CliRunner().invoke(app, ["ingest", str(log), "--dbc", str(DBC_7EC), "-o", str(out), "--raw"])
    assert res.exit_code == code, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and text in lines[0], res.stderr
    assert lines[0].startswith("warning: " if code == 0 else "error: ") and str(log) in lines[0]
    assert log.read_bytes() == before
    if code == 2:
        assert not out.exists() and list(tmp_path.iterdir()) == [log]


def test_obd2_pci_first_layout_and_declared_payload_layout_decode_the_real_log_identically(tmp_path):
    """The shared OBD2 DBC describes the raw frame, PCI byte first, in 8 bytes: the
    0x7E0 -> 0x7E8 default leaves it frame by frame.  The same signals described
    from the service byte on, with the pair declared, are reassembled first:
    every value and time is the same."""
    import re

    obd2 = Path(__file__).parent / "data" / "css-canedge" / "obd2-car"
    log = obd2 / "7512BE4D_00000427_00000001.MF4"
    pci_first = obd2 / "obd2_mode01_subset_handwritten.dbc"
    lines = [re.sub(r": (\d+)\|", lambda m: f": {int(m.group(1)) - 8}|", ln) if ln.startswith(" SG_") else ln
             for ln in pci_first.read_text().splitlines() if "PciLength" not in ln]
    payload = tmp_path / "obd2_payload.dbc"
    payload.write_text("\n".join(lines).replace(": 8 Vector__XXX", ": 7 Vector__XXX"))
    m = tmp_path / "m.toml"
    m.write_text(f'[can]\ndbc = ["{payload}"]\n[can.isotp]\npairs = [[0x7E0, 0x7E8]]\n')
    a, _ = ingest.read_raw(log, dbc=pci_first)
    assert "isotp" not in a.extra  # frame by frame
    b, _ = ingest.read_raw(log, mapping=m)
    pair = b.extra["isotp"]["can0:0x7E0->0x7E8"]
    assert pair["responses"] > 7000 and pair["dids"]["0x41 0x0C"] == 273
    assert sorted(b.signals) == sorted(k for k in a.signals if not k.endswith(".PciLength"))
    for k, s in b.signals.items():
        np.testing.assert_array_equal(s.v, a.signals[k].v)
        np.testing.assert_array_equal(s.t, a.signals[k].t)


def test_inspect_shows_responses_broken_responses_and_dids_per_pair(tmp_path):
    from hevval.ingest.survey import inspect_log

    rep = inspect_log(EV6_LOG, dbc=EV6_DBC)
    (p,) = rep.isotp
    assert (p.label, p.responses, p.broken) == ("can0:0x7E4->0x7EC", 74, 0)
    assert p.dids == {"0x62 0x0101": 24, "0x62 0x0102": 26, "0x62 0x0105": 24}
    # a log with a broken response: its reason is in the table
    good = segment(bytes.fromhex("620101") + bytes(range(59)))
    log = _candump(tmp_path / "gap.log", [(0.01 * i, 0x7EC, r) for i, r in enumerate(good + good[:3] + good[4:])])
    res = CliRunner().invoke(app, ["inspect", str(log), "--dbc", str(EV6_DBC)])
    assert res.exit_code == 0, res.output
    row = next(ln for ln in res.stdout.splitlines() if "can0:0x7E4->0x7EC" in ln)
    assert [c.strip() for c in row.split("│")[1:5]] == ["can0:0x7E4->0x7EC", "1", "1 (seq_gap 1)", "-"]  # the rest of the broken response is not stray
    assert "0x62 0x0101 (1)" in row
    res = CliRunner().invoke(app, ["inspect", str(EV6_LOG), "--mapping", str(EV6 / "ev6.toml")])
    row = next(ln for ln in res.stdout.splitlines() if "battery.soc" in ln)
    cells = [c.strip() for c in row.split("│")[1:8]]
    assert cells[:6] == ["battery.soc", "BMS_UDS_Response_7EC.SOC_BMS", "%", "% -> 1 (source)", "24", "0.18"]
    assert float(cells[6]) == pytest.approx(15.011, abs=1e-3)  # the one long gap between polls [s]


@pytest.mark.parametrize("section, msg", [
    ('[can.isotp]\npairs = [0x7E4, 0x7EC]\n', r"isotp pairs must be a list of \[request ID, response ID\]"),
])
def test_bad_isotp_section_is_one_line_naming_the_mapping(tmp_path, section, msg):
    """(A misspelt key, ``pair``, is refused when the mapping is read: tests/test_mapping_keys.py.)"""
    m = tmp_path / "m.toml"
    m.write_text(section)
    with pytest.raises(ingest.HevvalInputError, match=rf"m.toml: \[can\] {msg}"):
        ingest.read_raw(EV6_LOG, mapping=m, dbc=EV6_DBC)
