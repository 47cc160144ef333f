"""hevval on DBC files other labs wrote (tests/data/foreign, provenance in its README.md).

Each test guards one repair found by ``benchmarks/foreign_files.py`` on the
DBCs PyPI packages ship; the reference is cantools' own frame-by-frame
decoder or the bit layout written out by hand.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hevval.core.errors import HevvalInputError
from hevval.ingest.candecode import DbcSet, Frames, decode, load_dbcs

DATA = Path(__file__).parent / "data" / "foreign"
FILES = sorted(DATA.glob("*.dbc"))


def _decode_one(msg, data: np.ndarray):
    """hevval's decode of ``data`` (rows) as frames of ``msg`` alone: signal -> {row: value}, errors."""
    n = data.shape[0]
    key = (msg.frame_id, bool(msg.is_extended_frame))
    one = DbcSet(["x.dbc"], [msg], {key: msg}, {}, {msg.name: "x.dbc"})
    fr = Frames(np.arange(n, dtype=float), np.full(n, msg.frame_id), np.full(n, key[1]), np.zeros(n),
                np.full(n, data.shape[1]), data)
    r = next(iter(decode(fr, one, transport=False).messages.values()))
    return {k: dict(zip(s.t.astype(int).tolist(), s.v.tolist())) for k, s in r.signals.items()}, r.errors


def test_files_are_small_and_documented():
    readme = (DATA / "README.md").read_text()
    assert sum(f.stat().st_size for f in FILES) < 300_000
    for f in FILES:
        assert f.name in readme


def test_29bit_ids_without_extended_flag_are_read_as_29bit():
    """opendbc's Honda body DBC writes BO_ 318291879 (0x12F8BFA7) without bit 31; cantools refuses it."""
    d = load_dbcs(DATA / "honda_crv_ex_2017_body.dbc")
    m = d.message("BSM_STATUS_RIGHT")
    assert m.is_extended_frame and m.frame_id == 318291879
    assert any("0x12F8BFA7" in n and "29-bit" in n for n in d.notes)
    # the CM_/BA_/VAL_ references moved with the ID: issue_199 (cantools) has all of them
    d = load_dbcs(DATA / "issue_199.dbc")
    assert all(m.is_extended_frame for m in d.messages if m.frame_id > 0x7FF)
    assert any(s.choices for m in d.messages for s in m.signals)


@pytest.mark.parametrize("name, what", [("incorrect-val.dbc", "VAL_"), ("subaru_global_2017.dbc", "VAL_")])
def test_leftover_value_tables_of_undefined_signals_are_ignored(name, what):
    d = load_dbcs(DATA / name)
    assert d.messages
    assert any(n.startswith(f"{name}: {what} entry for signal") for n in d.notes)


def test_unrepairable_dbc_is_one_line_bad_input(tmp_path):
    p = tmp_path / "broken.dbc"
    p.write_text('VERSION ""\n\nBO_ 100 M: 8 X\n SG_ A : 0|8@1+ (1,0) [0|255] "" X\nBO_ oops\n')
    with pytest.raises(HevvalInputError) as e:
        load_dbcs(p)
    assert "not a readable DBC file" in str(e.value) and "\n" not in str(e.value)
    assert "line 5" in str(e.value)  # the position the parser stopped at


def test_overlapping_signals_dropped_rest_decoded():
    """cantools' issue_63: MaxRes (bits 32-47) overlaps HtrRes (40-55); cantools fails every frame.
    hevval drops the two, decodes the others, never returns the overlapped bits as a value."""
    d = load_dbcs(DATA / "issue_63.dbc")
    m = d.message("AFT1PSI2")
    assert set(d.dropped) == {("AFT1PSI2", "MaxRes"), ("AFT1PSI2", "HtrRes")}
    data = np.random.default_rng(1).integers(0, 256, size=(32, 8), dtype=np.uint8)
    got, errors = _decode_one(m, data)
    assert "MaxRes" not in got and "HtrRes" not in got and not errors
    word = data.astype(np.uint64)
    assert [got["DetectionStatus"][i] for i in range(32)] == (word[:, 0] & 0xF).tolist()
    assert [got["RegenFailedCount"][i] for i in range(32)] == word[:, 1].tolist()
    temp = (word[:, 2] | (word[:, 3] << np.uint64(8))).astype(float) * 0.03125 - 273
    assert np.array_equal([got["Temp"][i] for i in range(32)], temp)


def test_signal_wider_than_64_bits_is_dropped_not_a_crash(tmp_path):
    """canmatrix's j1939.dbc has text signals of 200 and 1600 bits in 8-byte messages."""
    p = tmp_path / "wide.dbc"
    p.write_text('VERSION ""\n\nBO_ 100 M: 8 X\n SG_ A : 0|8@1+ (1,0) [0|255] "" X\n'
                 ' SG_ Text : 8|200@1+ (1,0) [0|0] "" X\n')
    d = load_dbcs(p)
    assert d.dropped == {("M", "Text"): "200 bits wide (at most 64)"}
    got, _ = _decode_one(d.message("M"), np.arange(16, dtype=np.uint8).reshape(2, 8))
    assert got == {"A": {0: 0.0, 1: 8.0}}


def test_signal_beyond_message_length_is_dropped(tmp_path):
    """cantools' bad_message_length.dbc: a 1-byte message with a signal in byte 1 (read as zero padding before)."""
    p = tmp_path / "short.dbc"
    p.write_text('VERSION ""\n\nBO_ 1 Message1: 1 X\n SG_ Signal0 : 0|8@1+ (1,0) [0|255] "" X\n'
                 ' SG_ Signal1 : 8|1@1+ (1,0) [0|1] "" X\n')
    d = load_dbcs(p)
    assert ("Message1", "Signal1") in d.dropped
    assert [s.name for s in d.message("Message1").signals] == ["Signal0"]


def test_multiplexer_value_only_in_its_value_table_is_valid():
    """Tesla's VCLEFT_switchStatusIndex = 2 ("INVALID") has no signals; cantools decodes such frames."""
    d = load_dbcs(DATA / "tesla_model3_vehicle.dbc")
    m = d.message("VCLEFT_switchStatus")
    data = np.zeros((3, 8), dtype=np.uint8)
    data[:, 0] = [0, 1, 2]
    got, errors = _decode_one(m, data)
    assert not errors
    assert got["VCLEFT_switchStatusIndex"] == {0: 0.0, 1: 1.0, 2: 2.0}
    ref = m.decode(bytes(data[2]), decode_choices=False)
    assert set(ref) == {k for k, v in got.items() if 2 in v} == {"VCLEFT_switchStatusIndex"}


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_random_frames_decode_as_cantools(path):
    """Every message of every committed DBC, seeded random frames: hevval == cantools frame by frame."""
    d = load_dbcs(path)
    rng = np.random.default_rng(7)
    compared = 0
    for m in d.messages:
        data = rng.integers(0, 256, size=(24, max(m.length, 1)), dtype=np.uint8)
        for s in m.signals:  # half the frames with a valid multiplexer value
            if s.is_multiplexer and s.byte_order == "little_endian" and s.start % 8 == 0 and s.length == 8:
                ids = sorted({i for c in m.signals if c.multiplexer_signal == s.name for i in c.multiplexer_ids})
                data[12:, s.start // 8] = rng.choice(ids, 12)
        got, _ = _decode_one(m, data)
        for i in range(data.shape[0]):
            try:
                ref = m.decode(bytes(data[i]), decode_choices=False)
            except Exception:
                ref = {}
            mine = {k: v[i] for k, v in got.items() if i in v}
            assert mine.keys() == ref.keys(), (m.name, i)
            assert all(float(ref[k]) == mine[k] for k in ref), (m.name, i)
            compared += len(ref)
    assert compared > 0


def _issue63_log(tmp_path):
    from tests._cangen import write_candump

    data = np.random.default_rng(3).integers(0, 256, size=(20, 8), dtype=np.uint8)
    log = tmp_path / "aft.log"
    write_candump(log, np.arange(20) * 0.1, np.full(20, 0x18FC8BFE), data, np.full(20, 8), ext=np.ones(20, bool))
    return log


def test_inspect_lists_undecodable_signals_and_decodes_the_rest(tmp_path, cli):
    log = _issue63_log(tmp_path)
    code, out, err = cli("inspect", log, "--dbc", DATA / "issue_63.dbc")
    assert code == 0, err
    assert "undecodable_signals: AFT1PSI2.MaxRes (overlaps signal 'HtrRes')" in " ".join(out.split())
    assert "Temp" in out and "decode errors: 0" in out


def test_mapping_a_dropped_signal_is_exit_2_naming_it(tmp_path, cli):
    log = _issue63_log(tmp_path)
    m = tmp_path / "m.toml"
    m.write_text('[channels]\n"battery.voltage" = { source = "AFT1PSI2.HtrRes", unit = "V" }\n')
    code, out, err = cli("inspect", log, "--dbc", DATA / "issue_63.dbc", "--mapping", m)
    assert code == 2
    line = " ".join(err.split())
    assert "signal 'HtrRes' of message 'AFT1PSI2'" in line and "cannot be decoded: overlaps signal 'MaxRes'" in line
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("spelling, key", [
    ("Unit_MinutInver", "rpm"), ("Unit_KiloMeterPerHour", "km/h"), ("Unit_DegreCelsi", "degC"),
    ("Unit_NewtoMeter", "N m"), ("Unit_PerCent", "%"), ("Unit_Amper", "A"), ("Unit_Volt", "V"),
    ("Unit_Bar", "bar"), ("U/  min", "rpm"), ("Meters", "m"), ("Amps", "A"), ("deg/sec", "deg/s"),
])
def test_unit_spellings_of_foreign_dbcs(spelling, key):
    """CANdb++ unit names (VW DBCs in opendbc) and spelled-out units, as foreign DBCs write them."""
    from hevval.core import units
    assert units.normalize(spelling) == key


def test_candb_unit_factors_against_closed_form():
    from hevval.core import units
    assert units.factor("Unit_MinutInver", "rad/s") == pytest.approx(2 * np.pi / 60)
    assert units.factor("Unit_centiNewtoMeter", "N m") == pytest.approx(0.01)
    assert units.to_si(np.array([20.0]), "Unit_DegreCelsi", "K")[0] == pytest.approx(293.15)
    with pytest.raises(units.UnitError):
        units.factor("Unit_KiloMeterPerHour", "rad/s")  # a speed is not an angular speed


def test_random_layouts_keep_only_decodable_signals_and_match_cantools(tmp_path):
    """Property (hypothesis, fixed seed): for random signal layouts written as DBC text, the signals
    hevval keeps pass cantools' strict layout check (fit in the message, no overlap), every 65+-bit
    or out-of-frame signal is dropped, and random frames decode as cantools decodes them."""
    import cantools
    from hypothesis import HealthCheck, given, seed, settings
    from hypothesis import strategies as st

    sig = st.tuples(st.integers(0, 71), st.integers(1, 72), st.booleans(), st.booleans())

    @seed(11)
    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(st.lists(sig, min_size=1, max_size=6), st.integers(1, 8), st.integers(0, 2**32 - 1))
    def check(layout, length, rs):
        lines = [f"BO_ 100 M: {length} X"]
        for k, (start, n, little, signed) in enumerate(layout):
            lines.append(f' SG_ S{k} : {start}|{n}@{1 if little else 0}{"-" if signed else "+"} (1,0) [0|0] "" X')
        p = tmp_path / "r.dbc"
        p.write_text('VERSION ""\n\n' + "\n".join(lines) + "\n")
        try:
            d = load_dbcs(p)
        except HevvalInputError:
            return  # a layout cantools itself cannot place (e.g. big-endian start before bit 0)
        kept = d.message("M").signals
        assert {s.name for s in kept} | {s for _, s in d.dropped} == {f"S{k}" for k in range(len(layout))}
        for (_, name), why in d.dropped.items():
            k = int(name[1:])
            assert layout[k][1] <= 64 or "64" in why
        if not kept:
            return
        ref = cantools.database.can.Message(100, "M", length, [s for s in kept], strict=True)  # raises if bad
        data = np.random.default_rng(rs).integers(0, 256, size=(8, length), dtype=np.uint8)
        got, errors = _decode_one(d.message("M"), data)
        assert not errors
        for i in range(8):
            exp = ref.decode(bytes(data[i]), decode_choices=False)
            assert {k: got[k][i] for k in exp} == {k: float(v) for k, v in exp.items()}

    check()


def test_repaired_ids_keep_their_references(tmp_path):
    """Property (hypothesis, fixed seed): IDs of any width written without the flag, each with a value
    table, a comment and a leftover VAL_ for a missing signal: every message loads at its ID, extended
    exactly when wider than 11 bits, with its own value table and comment."""
    from hypothesis import HealthCheck, given, seed, settings
    from hypothesis import strategies as st

    @seed(5)
    @settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(st.lists(st.integers(1, 2**29 - 1), min_size=1, max_size=5, unique=True))
    def check(ids):
        body, tail = ['VERSION ""', ""], []
        for k, fid in enumerate(ids):
            body += [f"BO_ {fid} M{k}: 8 X", f' SG_ S : 0|8@1+ (1,0) [0|255] "" X', ""]
            tail += [f'CM_ SG_ {fid} S "c{k}";', f'VAL_ {fid} S {k} "v{k}" ;', f'VAL_ {fid} Gone 0 "x" ;']
        p = tmp_path / "ids.dbc"
        p.write_text("\n".join(body + tail) + "\n")
        d = load_dbcs(p)
        for k, fid in enumerate(ids):
            m = d.message(f"M{k}")
            assert (m.frame_id, m.is_extended_frame) == (fid, fid > 0x7FF)
            s = m.signals[0]
            assert dict(s.choices) == {k: f"v{k}"} and s.comment == f"c{k}"
        assert sum("Gone" in n for n in d.notes) == len(ids)

    check()
