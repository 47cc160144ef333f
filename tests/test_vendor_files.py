"""Vendor files as they come (issue 20, items 1-3): a DBC named from a shared folder, a
UDS response longer than its DBC declares, and "no samples" errors that say what happened
to the frames.  The held-out vendor files are not in the repo: each defect is rebuilt in
the test from the real EV6 log (tests/data/css-canedge) or from frames the test makes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hevval import ingest
from hevval.cli import app
from hevval.core.errors import HevvalInputError

EV6 = Path(__file__).parent / "data" / "css-canedge" / "kia-ev6-uds"
EV6_LOG = EV6 / "2F6913DB_00001089_00000001-63BEF5CD.candump.log"
EV6_DBC = EV6 / "kia_ev6_bms_uds_handwritten.dbc"
CHANNELS = ('[channels]\n"battery.soc" = { source = "BMS_UDS_Response_7EC.SOC_BMS" }\n'
            '"battery.current" = { source = "BMS_UDS_Response_7EC.BatteryCurrent", sign = -1 }\n'
            '"battery.voltage" = { source = "BMS_UDS_Response_7EC.BatteryDCVoltage" }\n')


# ----------------------------------------------------------------------------- item 3: where labs keep DBCs
def _lab(tmp_path: Path, dbc_name: str) -> Path:
    """lab/mappings/ev6.toml naming a DBC in lab/dbc/ (the mapping's folder holds no DBC)."""
    (tmp_path / "lab" / "dbc").mkdir(parents=True)
    (tmp_path / "lab" / "mappings").mkdir()
    (tmp_path / "lab" / "dbc" / "kia.dbc").write_bytes(EV6_DBC.read_bytes())
    m = tmp_path / "lab" / "mappings" / "ev6.toml"
    m.write_text(f'[can]\ndbc = ["{dbc_name}"]\n[can.isotp]\npairs = [[0x7E4, 0x7EC]]\n' + CHANNELS)
    return m


@pytest.mark.parametrize("name", ["../dbc/kia.dbc", "ABSOLUTE"])
def test_a_mapping_names_a_dbc_in_a_shared_folder(tmp_path, name):
    if name == "ABSOLUTE":
        name = str(tmp_path / "lab" / "dbc" / "kia.dbc")
    m = _lab(tmp_path, name)
    cwd = os.getcwd()
    os.chdir(tmp_path)  # relative to the mapping's folder, not to where hevval runs
    try:
        run = ingest.read(EV6_LOG, mapping=m)
    finally:
        os.chdir(cwd)
    ref = ingest.read(EV6_LOG, mapping=m, dbc=EV6_DBC)
    for ch in ("battery.soc", "battery.current", "battery.voltage"):
        np.testing.assert_array_equal(run[ch], ref[ch])
    assert run.meta.extra["dbc"] == [str((tmp_path / "lab" / "dbc" / "kia.dbc").resolve())]


@pytest.mark.parametrize("name, expect", [
    ("../dbc/none.dbc", "[can] dbc: DBC file ../dbc/none.dbc not found"),
    ("/dev/zero", "not a regular file"),
    ("../dbc", "DBC file is a directory"),
    ("/etc/passwd", "not a readable DBC file"),
    ("../dbc/\x1b[31mred.dbc", "\\x1b[31mred.dbc not found"),
])
def test_the_guards_that_matter_stay(tmp_path, name, expect):
    m = _lab(tmp_path, name.replace("\x1b", "\\u001b"))
    with pytest.raises(HevvalInputError) as e:
        ingest.read(EV6_LOG, mapping=m)
    assert expect in str(e.value) and "root:" not in str(e.value) and "\x1b" not in str(e.value)


def test_a_dbc_over_the_size_cap_is_refused(tmp_path, monkeypatch):
    m = _lab(tmp_path, "../dbc/kia.dbc")
    monkeypatch.setenv("HEVVAL_MAX_DATA_FILE", "100")
    with pytest.raises(HevvalInputError, match="over the limit of 100 bytes"):
        ingest.read(EV6_LOG, mapping=m)


# ----------------------------------------------------------------------------- items 1-2: longer payloads, what happened
VENDOR_DBC = '''VERSION ""
NS_ :
BS_:
BU_: BMS
BO_ 2028 BMS_UDS_Response_7EC: {length} BMS
 SG_ Service M : 7|8@0+ (1,0) [0|255] "" Vector__XXX
 SG_ DID m98M : 15|16@0+ (1,0) [0|65535] "" Vector__XXX
 SG_ SOC_BMS m257 : 63|8@0+ (0.5,0) [0|100] "%" Vector__XXX
 SG_ BatteryCurrent m257 : 111|16@0- (0.1,0) [-3276.8|3276.7] "A" Vector__XXX
 SG_ BatteryDCVoltage m257 : 127|16@0+ (0.1,0) [0|6553.5] "V" Vector__XXX
 SG_ LastByte m257 : {last}|8@0+ (1,0) [0|255] "" Vector__XXX
 SG_ CellVoltage01 m258 : 55|8@0+ (0.02,0) [0|5.1] "V" Vector__XXX
 SG_ Soh m261 : 215|16@0+ (0.1,0) [0|6553.5] "%" Vector__XXX
 SG_ Odometer m259 : 63|24@0+ (0.1,0) [0|1677721.5] "km" Vector__XXX
SG_MUL_VAL_ 2028 DID Service 98-98;
SG_MUL_VAL_ 2028 SOC_BMS DID 257-257;
SG_MUL_VAL_ 2028 BatteryCurrent DID 257-257;
SG_MUL_VAL_ 2028 BatteryDCVoltage DID 257-257;
SG_MUL_VAL_ 2028 LastByte DID 257-257;
SG_MUL_VAL_ 2028 CellVoltage01 DID 258-258;
SG_MUL_VAL_ 2028 Soh DID 261-261;
SG_MUL_VAL_ 2028 Odometer DID 259-259;
'''


def _vendor(tmp_path, length: int, last_byte: int, extra: str = "") -> Path:
    """The vendor's layout: every polled DID in one multiplexed message of ``length`` bytes, and a
    signal in byte ``last_byte`` of the 0x0101 answer (which the ECU sends 62 bytes long)."""
    d = tmp_path / "vendor"
    d.mkdir(exist_ok=True)
    (d / "bms.dbc").write_text(VENDOR_DBC.format(length=length, last=8 * last_byte + 7))
    m = d / "ev6.toml"
    m.write_text('[can]\ndbc = ["bms.dbc"]\n[can.isotp]\npairs = [[0x7E4, 0x7EC]]\n' + CHANNELS + extra)
    return m


def _reference(dbc: Path, did: bytes):
    """can-isotp's reassembly and cantools' decoding of the DID's answers (tests/test_isotp.py)."""
    import cantools

    from hevval.ingest import _canlog
    from test_isotp import _can_isotp_responses

    frames, _ = _canlog.read_frames(EV6_LOG)
    msg = cantools.database.load_file(dbc, strict=False).get_message_by_name("BMS_UDS_Response_7EC")
    got = _can_isotp_responses(frames, "can0", 0x7EC, 0x7E4)
    return [(t, p, msg.decode(p, decode_choices=False)) for t, p in got if p[:3] == did]


def test_an_answer_longer_than_the_dbc_declares_decodes_its_declared_bytes(tmp_path):
    """Issue 20 item 1: the vendor's DBC declares 61 bytes for DID 0x0101, the ECU answers 62.
    Before: every answer dropped (too_long), SOC, current and voltage 0 samples, exit 2."""
    m = _vendor(tmp_path, 61, 60)
    ref = _reference(tmp_path / "vendor" / "bms.dbc", b"\x62\x01\x01")
    assert len(ref) == 24 and {len(p) for _, p, _ in ref} == {62}  # cantools decodes the 62-byte answers
    raw, _ = ingest.read_raw(EV6_LOG, mapping=m)
    assert raw.extra["notices"] == ["BMS_UDS_Response_7EC on can0: 24 payload(s) longer than the DBC's 61 bytes "
                                    "(got 62): the declared 61 bytes decoded"]
    raw, _ = ingest.read_raw(EV6_LOG, dbc=tmp_path / "vendor" / "bms.dbc")  # every signal
    for name in ("SOC_BMS", "BatteryCurrent", "BatteryDCVoltage", "LastByte"):
        s = raw.signals[f"BMS_UDS_Response_7EC.{name}"]
        np.testing.assert_array_equal(s.v, [d[name] for _, _, d in ref])  # bit for bit
        np.testing.assert_array_equal(s.t + raw.start_time, [t for t, _, _ in ref])
    assert raw.extra["isotp"]["can0:0x7E4->0x7EC"]["broken"] == 0
    run = ingest.read(EV6_LOG, mapping=m)
    assert run.names == ["battery.current", "battery.soc", "battery.voltage"]
    # said once: inspect's decoding note, not a warning on every command
    res = CliRunner().invoke(app, ["inspect", str(EV6_LOG), "--mapping", str(m)])
    assert res.exit_code == 0 and res.stderr == ""
    assert res.stdout.count("24 payload(s) longer than the DBC's 61 bytes (got 62)") == 1


def test_an_answer_shorter_than_a_signal_needs_is_refused_naming_both_lengths(tmp_path):
    """A signal at byte 62 of an answer of 62 bytes (0..61): never read from padding."""
    m = _vendor(tmp_path, 63, 62, '"dyno.last" = { source = "BMS_UDS_Response_7EC.LastByte" }\n')
    with pytest.raises(HevvalInputError) as e:
        ingest.read(EV6_LOG, mapping=m)
    what = e.value.what
    assert "signal 'BMS_UDS_Response_7EC.LastByte' has 0 decoded sample(s)" in what
    assert "24 had Service = 98, DID = 257" in what
    assert "24 of those too short for 'LastByte' (62 bytes; it needs 63, the DBC declares 63)" in what
    assert "ISO-TP can0:0x7E4->0x7EC: 74 responses, 0 broken" in what


def test_no_samples_says_what_happened_to_the_frames(tmp_path):
    """Issue 20 item 2: the value never polled (DID 0x0103) -- before: "0 decoded sample(s) in
    50 frames (multiplexed value never sent?)" whatever the cause."""
    m = _vendor(tmp_path, 62, 61, '"dyno.odo" = { source = "BMS_UDS_Response_7EC.Odometer" }\n')
    with pytest.raises(HevvalInputError) as e:
        ingest.read(EV6_LOG, mapping=m)
    what = e.value.what
    assert "74 frame(s) of message 'BMS_UDS_Response_7EC', 74 decoded" in what
    assert "0 had Service = 98, DID = 259" in what
    assert "the responses were 0x62 0x0101 x24, 0x62 0x0102 x26, 0x62 0x0105 x24" in what


def _broken_log(tmp_path) -> Path:
    """The EV6 log with the second consecutive frame of every 0x0101 answer lost, and a second
    pair 0x7E5 -> 0x7ED whose responses are all broken too."""
    out = []
    lost = False
    for line in EV6_LOG.read_text().splitlines():
        stamp, bus, frame = line.split()
        fid, data = frame.split("#")
        if fid == "7EC" and data.startswith("103E620101"):
            lost = True  # a first frame of a 0x0101 answer (62 bytes)
        elif fid == "7EC" and data.startswith("22") and lost:
            lost = False
            continue  # its second consecutive frame never arrives
        out.append(line)
        if fid == "7EC" and data.startswith("10"):  # the same first frame on 0x7ED, never continued
            out.append(f"{stamp} {bus} 7ED#{data}")
    p = tmp_path / "broken.log"
    p.write_text("\n".join(out) + "\n")
    return p


def test_broken_sequences_are_named_and_warned_in_validate_and_inspect_for_mapped_ids_only(tmp_path):
    log = _broken_log(tmp_path)
    d = tmp_path / "vendor"
    d.mkdir()
    other = 'BO_ 2029 Other_7ED: 62 BMS\n SG_ X : 7|8@0+ (1,0) [0|255] "" Vector__XXX\n'
    (d / "bms.dbc").write_text(VENDOR_DBC.format(length=62, last=8 * 61 + 7).replace(
        "SG_MUL_VAL_ 2028 DID", other + "SG_MUL_VAL_ 2028 DID", 1))
    m = d / "ev6.toml"
    m.write_text('[can]\ndbc = ["bms.dbc"]\n[can.isotp]\npairs = [[0x7E4, 0x7EC], [0x7E5, 0x7ED]]\n' + CHANNELS)
    with pytest.raises(HevvalInputError) as e:
        ingest.read(log, mapping=m)
    assert "ISO-TP can0:0x7E4->0x7EC: 50 responses, 24 broken (seq_gap 24)" in e.value.what
    assert "0 had Service = 98, DID = 257" in e.value.what
    # with the other DIDs mapped the run reads; the broken 0x0101 answers are one warning line in
    # validate and in inspect, and the unmapped 0x7ED pair's are not
    m.write_text(m.read_text().split("[channels]")[0]
                 + '[channels]\n"dyno.cell" = { source = "BMS_UDS_Response_7EC.CellVoltage01" }\n')
    for args in (["validate", str(log), "--mapping", str(m), "--checks", "soc"], ["inspect", str(log), "--mapping", str(m)]):
        res = CliRunner().invoke(app, args)
        warns = [ln for ln in res.stderr.splitlines() if ln.startswith("warning:")]
        assert warns == [f"warning: {log}: ISO-TP can0:0x7E4->0x7EC: 50 responses, 24 broken (seq_gap 24)"], res.stderr


def test_the_notice_is_in_validate_v_and_in_the_html_report(tmp_path):
    m = _vendor(tmp_path, 61, 60)
    out = tmp_path / "r.html"
    res = CliRunner().invoke(app, ["validate", str(EV6_LOG), "--mapping", str(m), "--checks", "soc", "-v",
                                   "--html", str(out)])
    assert res.exit_code in (0, 1), res.output
    text = res.stdout
    assert text.count("decoding: BMS_UDS_Response_7EC on can0: 24 payload(s) longer than the DBC's 61 bytes") == 1
    html = out.read_text()
    assert "decoding notice" in html and "the declared 61 bytes decoded" in html
    # the native rate of the polled channels, not the 20 Hz of the time base
    assert "channels as logged" in html and "battery.soc: 24 samples, 0.184 Hz" in html
