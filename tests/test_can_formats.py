"""CAN log formats (ASC, BLF, TRC, candump with CAN FD) and every bad input, through
the library and the CLI (exit 2, one line naming file and message or signal)."""

from __future__ import annotations

import collections

import can
import cantools
import numpy as np
import pytest
from typer.testing import CliRunner

from _cangen import POWERTRAIN_DBC, random_frames, write_candump
from hevval import ingest
from hevval.cli import app
from hevval.core.errors import HevvalInputError

FD_DBC = POWERTRAIN_DBC + '''
BO_ 2147484160 Inverter_FD: 64 MCU
 SG_ PhaseCurrentU : 0|16@1- (0.1,0) [-3276.8|3276.7] "A" HCU
 SG_ Harmonics : 400|24@1+ (1,0) [0|16777215] "" HCU
 SG_ DcLink : 495|16@0+ (0.02,0) [0|1310.7] "V" HCU
'''


def _messages(n=400, seed=3, channels=(0,)):
    t, ids, data, lengths = random_frames(n, seed)
    t = t - t[0] + 1.0  # ASC/TRC keep relative time
    out = []
    for k, (ti, i, d, ln) in enumerate(zip(t, ids, data, lengths)):
        out.append(can.Message(timestamp=float(ti), arbitration_id=int(i), is_extended_id=False,
                               data=bytes(d[:ln]), channel=channels[k % len(channels)]))
    return out


def _reference(db, msgs):
    ref = collections.defaultdict(list)
    for m in msgs:
        dm = db.get_message_by_frame_id(m.arbitration_id)
        for k, v in dm.decode(bytes(m.data), decode_choices=False).items():
            ref[f"{dm.name}.{k}"].append(v)
    return ref


@pytest.fixture()
def dbc(tmp_path):
    p = tmp_path / "powertrain.dbc"
    p.write_text(FD_DBC)
    return p


@pytest.mark.parametrize("suffix,writer", [(".asc", can.ASCWriter), (".blf", can.BLFWriter), (".trc", can.TRCWriter)])
def test_python_can_formats_round_trip(tmp_path, dbc, suffix, writer):
    msgs = _messages()
    path = tmp_path / f"bench{suffix}"
    w = writer(str(path))
    for m in msgs:
        w.on_message_received(m)
    w.stop()
    raw, _ = ingest.read_raw(path, dbc=dbc)
    ref = _reference(cantools.database.load_file(dbc), msgs)
    assert set(raw.signals) == set(ref)
    for name, vals in ref.items():
        np.testing.assert_array_equal(raw.signals[name].v, vals, err_msg=f"{suffix} {name}")
    assert raw.format == suffix[1:]


def test_blf_two_channels_named_from_zero(tmp_path, dbc):
    msgs = _messages(channels=(0, 1))
    path = tmp_path / "two.blf"
    with can.BLFWriter(str(path)) as w:
        for m in msgs:
            w.on_message_received(m)
    raw, _ = ingest.read_raw(path, dbc=dbc)
    assert raw.extra["buses"] == ["can0", "can1"] or sorted(raw.extra["buses"]) == ["can0", "can1"]
    assert "can0:ECU_Status.EngSpeed" in raw.signals and "can1:ECU_Status.EngSpeed" in raw.signals
    m = tmp_path / "m.toml"
    m.write_text('[can]\nbuses = { can1 = "pt" }\n[channels]\n"engine.speed" = { source = "ECU_Status.EngSpeed", unit = "rpm" }\n')
    run = ingest.read(path, mapping=m, dbc=dbc)  # only bus can1, renamed: the bare name is unique again
    assert "engine.speed" in run


def test_candump_can_fd_and_extended(tmp_path, dbc):
    rng = np.random.default_rng(5)
    payloads = rng.integers(0, 256, size=(30, 64), dtype=np.uint8)
    lines = [f"({100 + 0.01 * k:.6f}) can0 00000200##1{bytes(p).hex().upper()}\n" for k, p in enumerate(payloads)]
    lines.insert(3, "(100.015000) can0 123#R\n")  # a remote frame: counted, no data
    log = tmp_path / "fd.log"
    log.write_text("".join(lines))
    raw, _ = ingest.read_raw(log, dbc=dbc)
    db = cantools.database.load_file(dbc)
    for sig in ("PhaseCurrentU", "Harmonics", "DcLink"):
        want = [db.decode_message("Inverter_FD", bytes(p), decode_choices=False)[sig] for p in payloads]
        np.testing.assert_array_equal(raw.signals[f"Inverter_FD.{sig}"].v, want)
    assert raw.extra["fd_frames"] == 30 and raw.extra["remote_frames"] == 1
    # python-can's own candump reader sees the same frames
    ref = [m for m in can.LogReader(str(log)) if not m.is_remote_frame]
    assert len(ref) == 30 and all(bytes(m.data) == bytes(p) for m, p in zip(ref, payloads))


# ----------------------------------------------------------------------------- bad input
runner = CliRunner()


def _cli(*args):
    res = runner.invoke(app, [str(a) for a in args])
    return res.exit_code, (res.stderr if hasattr(res, "stderr") else res.output).strip()


def _frames_log(tmp_path, name="pt.log", n=200):
    t, ids, data, lengths = random_frames(n, 7)
    log = tmp_path / name
    write_candump(log, t, ids, data, lengths)
    return log


def _bad(tmp_path, args, *needles):
    """The error through the library and through the CLI (exit 2, one line)."""
    code, err = _cli("inspect", *args)
    assert code == 2, err
    assert err.startswith("error: ") and "\n" not in err
    for n in needles:
        assert n in err, err
    return err


def test_unknown_file_type(tmp_path, dbc):
    p = tmp_path / "bench.xyz"
    p.write_text("x")
    with pytest.raises(HevvalInputError, match="unknown file type '.xyz'"):
        ingest.read(p, dbc=dbc)
    _bad(tmp_path, [p, "--dbc", dbc], "bench.xyz", "unknown file type")


def test_dbc_syntax_error(tmp_path):
    bad = tmp_path / "broken.dbc"
    bad.write_text(POWERTRAIN_DBC.replace("BO_ 257 ECU_Status: 8 ECU", "BO_ 257 ECU_Status 8 ECU ]["))
    log = _frames_log(tmp_path)
    with pytest.raises(HevvalInputError, match="broken.dbc: not a readable DBC file"):
        ingest.read(log, dbc=bad)
    _bad(tmp_path, [log, "--dbc", bad], "broken.dbc", "not a readable DBC")


def test_mapping_signal_missing_from_dbc(tmp_path, dbc):
    log = _frames_log(tmp_path)
    m = tmp_path / "bench.toml"
    m.write_text('[channels]\n"engine.speed" = { source = "ECU_Status.EngSpeeed", unit = "rpm" }\n')
    with pytest.raises(HevvalInputError, match=r"bench.toml: .*message 'ECU_Status' in DBC powertrain.dbc has no signal 'EngSpeeed'"):
        ingest.read(log, mapping=m, dbc=dbc)
    m.write_text('[channels]\n"engine.speed" = { source = "NoSuchMsg.EngSpeed", unit = "rpm" }\n')
    with pytest.raises(HevvalInputError, match="DBC powertrain.dbc has no message 'NoSuchMsg'"):
        ingest.read(log, mapping=m, dbc=dbc)
    code, err = _cli("ingest", log, "--dbc", dbc, "--mapping", m, "-o", tmp_path / "o.csv")
    assert code == 2 and "bench.toml" in err and "NoSuchMsg" in err


def test_wrong_dlc_counted_and_fatal_when_all_frames_fail(tmp_path, dbc):
    lines = [f"({1.0 + 0.01 * k:.6f}) can0 101#0011223344\n" for k in range(50)]  # ECU_Status needs 8 bytes
    lines += [f"({1.0 + 0.01 * k:.6f}) can0 107#{k:02X}00000000000000\n" for k in range(50)]
    log = tmp_path / "dlc.log"
    log.write_text("".join(lines))
    raw, _ = ingest.read_raw(log, dbc=dbc)
    assert raw.extra["decode_errors"] == {"ECU_Status": 50}
    assert "ECU_Status.EngSpeed" not in raw.signals and "Vehicle_Dyn.VehSpeed" in raw.signals
    m = tmp_path / "m.toml"
    m.write_text('[channels]\n"engine.speed" = { source = "ECU_Status.EngSpeed", unit = "rpm" }\n')
    with pytest.raises(HevvalInputError, match=r"dlc.log: .*all 50 frames of message 'ECU_Status' failed to decode "
                                               r"\(frame shorter than DBC length 8 \(got 5\) x50\)"):
        ingest.read(log, mapping=m, dbc=dbc)
    only_bad = tmp_path / "only_bad.log"
    only_bad.write_text("".join(lines[:50]))
    with pytest.raises(HevvalInputError, match="no frame decodable with powertrain.dbc: every matching frame failed"):
        ingest.read_raw(only_bad, dbc=dbc)
    _bad(tmp_path, [only_bad, "--dbc", dbc], "only_bad.log", "ECU_Status", "shorter than DBC length 8")
    # inspect reports the errors per message
    from hevval.ingest.survey import inspect_log

    rep = inspect_log(log, dbc=dbc)
    assert rep.decode_errors == {"ECU_Status": 50}


def test_log_with_no_decodable_frame(tmp_path, dbc):
    log = tmp_path / "other.log"
    log.write_text("".join(f"({k:.6f}) can0 7DF#0201050000000000\n" for k in range(1, 20)))
    with pytest.raises(HevvalInputError, match=r"other.log: no frame decodable with powertrain.dbc: .*0x7DF \(19\)"):
        ingest.read(log, dbc=dbc)
    _bad(tmp_path, [log, "--dbc", dbc], "other.log", "no frame decodable", "0x7DF")


def test_not_a_candump_file(tmp_path, dbc):
    log = tmp_path / "text.log"
    log.write_text("(1.0) can0 101#0011223344556677\nhello world\n")
    with pytest.raises(HevvalInputError, match="text.log: line 2: not a candump -l frame line: 'hello world'"):
        ingest.read(log, dbc=dbc)


def test_raw_can_without_dbc(tmp_path):
    log = _frames_log(tmp_path)
    with pytest.raises(HevvalInputError, match="need a DBC file"):
        ingest.read(log)
    code, err = _cli("ingest", log, "-o", tmp_path / "x.csv")
    assert code == 2 and "pt.log" in err and "DBC" in err


def test_bad_can_section(tmp_path, dbc):
    log = _frames_log(tmp_path)
    m = tmp_path / "m.toml"
    m.write_text('[can]\nj1939_sa = 3\n[channels]\n"engine.speed" = { source = "ECU_Status.EngSpeed", unit = "rpm" }\n')
    with pytest.raises(HevvalInputError, match=r"m.toml: \[can\] unknown key 'j1939_sa' .* did you mean 'j1939_source_address'\?"):
        ingest.read(log, mapping=m, dbc=dbc)


def test_several_dbcs(tmp_path, dbc):
    extra = tmp_path / "extra.dbc"
    extra.write_text('VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_: X\n\nBO_ 2015 Diag: 8 X\n SG_ B0 : 0|8@1+ (1,0) [0|255] "" X\n')
    log = _frames_log(tmp_path)
    with open(log, "a") as f:
        f.write("".join(f"({1_800_000_000 + k:.6f}) can0 7DF#0{k % 10}00000000000000\n" for k in range(5)))
    raw, _ = ingest.read_raw(log, dbc=[dbc, extra])
    assert raw.signals["Diag.B0"].v.tolist() == [0, 1, 2, 3, 4]
    code, _ = _cli("inspect", log, "--dbc", dbc, "--dbc", extra)
    assert code == 0
    with pytest.raises(HevvalInputError, match="also defined"):
        ingest.read_raw(log, dbc=[dbc, dbc])
