"""``hevval init``: a mapping scaffolded from each shared real log validates without hand edits
(or the validation says exactly which channels are missing), and its guesses equal the mappings
written by hand for the same logs (tests/data, datasets/realdata): the same source, unit and sign."""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import ROOT
from hevval.scaffold import mapping_guess as mg

SHARED = ROOT.parent / "shared" / "realdata"
CSS = ROOT / "tests" / "data" / "css-canedge"
MOTIVES_BEV = ROOT / "datasets" / "vehicles" / "motives_bev"
needs_shared = pytest.mark.skipif(not SHARED.is_dir(), reason="../shared/realdata is not beside the checkout")

#: each shared real log: (log, DBCs, the mapping written by hand for it, validate's extra arguments)
LOGS = {
    "motives-hwfet": (SHARED / "motives-bev-dyno" / "07_HWYFET_1.csv", [],
                      ROOT / "datasets" / "realdata" / "motives_bev" / "mapping.toml",
                      ["--vehicle", MOTIVES_BEV, "--soc0", "ocv"]),
    "motives-nycc": (SHARED / "motives-bev-dyno" / "10_NYCC_1.csv", [],
                     ROOT / "datasets" / "realdata" / "motives_bev" / "mapping.toml",
                     ["--vehicle", MOTIVES_BEV, "--soc0", "ocv"]),
    "j1939-truck": (SHARED / "css-canedge" / "j1939-truck-idle" / "11111111_00000012_00000001.MF4",
                    [SHARED / "css-canedge" / "j1939-truck-idle" / "j1939_subset_handwritten.dbc"],
                    CSS / "j1939-truck-idle" / "truck.toml", []),
    "obd2-car": (SHARED / "css-canedge" / "obd2-car" / "7512BE4D_00000427_00000001.MF4",
                 [SHARED / "css-canedge" / "obd2-car" / "obd2_mode01_subset_handwritten.dbc"],
                 CSS / "obd2-car" / "obd2.toml", []),
    "ev6-candump": (SHARED / "css-canedge" / "kia-ev6-uds" / "2F6913DB_00001089_00000001-63BEF5CD.candump.log",
                    [CSS / "kia-ev6-uds" / "kia_ev6_bms_uds_handwritten.dbc"],
                    CSS / "kia-ev6-uds" / "ev6.toml", []),
    "ev6-mf4": (SHARED / "css-canedge" / "kia-ev6-uds" / "2F6913DB_00001089_00000001-63BEF5CD.MF4",
                [CSS / "kia-ev6-uds" / "kia_ev6_bms_uds_handwritten.dbc"],
                CSS / "kia-ev6-uds" / "ev6.toml", []),
}


@pytest.fixture(scope="module")
def scaffolded(tmp_path_factory):
    """Each log and its DBCs copied into a folder of its own (the shared folder is read-only), then
    `hevval init LOG [--dbc D] -o mapping.toml` there."""
    from typer.testing import CliRunner

    from hevval.cli import app

    if not SHARED.is_dir():
        pytest.skip("../shared/realdata is not beside the checkout")
    out = {}
    for key, (log, dbcs, _hand, _extra) in LOGS.items():
        d = tmp_path_factory.mktemp(key)
        shutil.copy(log, d / log.name)
        for p in dbcs:
            shutil.copy(p, d / p.name)
        args = ["init", str(d / log.name), "-o", str(d / "mapping.toml")]
        for p in dbcs:
            args += ["--dbc", str(d / p.name)]
        res = CliRunner().invoke(app, args)
        assert res.exit_code == 0, (key, res.output)
        out[key] = (d, d / log.name, res.output)
    return out


@needs_shared
@pytest.mark.parametrize("key", LOGS)
def test_init_guesses_what_the_hand_written_mapping_says(scaffolded, key):
    d, _log, _out = scaffolded[key]
    got = tomllib.loads((d / "mapping.toml").read_text())
    hand = tomllib.loads(LOGS[key][2].read_text())
    for channel, spec in hand["channels"].items():
        spec = {"source": spec} if isinstance(spec, str) else spec
        assert channel in got["channels"], (key, channel)
        g = got["channels"][channel]
        assert g["source"] == spec["source"], (key, channel)
        assert g.get("sign", 1) == spec.get("sign", 1), (key, channel)  # the current's sign, from physics
        hand_unit = spec.get("unit")
        if hand_unit is not None:  # the hand mapping may leave the DBC's unit implicit
            from hevval.core.channels import unit_of

            from hevval.core import units

            # a guess without unit takes the source's own (none in a CSV: SI); spellings may differ (l/h, L/h)
            si = unit_of(channel)
            assert (units.factor(g.get("unit") or si, si, units.DIESEL_DENSITY)
                    == pytest.approx(units.factor(hand_unit, si, units.DIESEL_DENSITY))), (key, channel)
    if "time" in hand:
        assert got["time"]["source"] == hand["time"]["source"] and got["time"]["unit"] == hand["time"]["unit"]


@needs_shared
@pytest.mark.parametrize("key", LOGS)
def test_the_scaffolded_mapping_validates_or_names_what_is_missing(scaffolded, key):
    from typer.testing import CliRunner

    from hevval.cli import app

    d, log, _out = scaffolded[key]
    extra = [str(x) for x in LOGS[key][3]]
    res = CliRunner().invoke(app, ["validate", str(log), "--mapping", str(d / "mapping.toml"), "-q",
                                   "--json", str(d / "v.json"), *extra])
    assert res.exit_code in (0, 1), (key, res.output)  # a verdict, not bad input
    doc = json.loads((d / "v.json").read_text())
    text = (d / "mapping.toml").read_text()
    for c in doc["checks"]:
        line = next(x for x in text.splitlines() if x.startswith(f"#   {c['name']}: "))
        if c["status"] == "ok":
            assert "runs" in line, (key, c["name"])
        else:
            # the mapping said it would not run, and the skip reason names what is missing
            reason = c["reason"] or ""
            if "skipped: needs" in line:
                missing = line.split("skipped: needs ")[1].split(", ")
                assert "vehicle has no" in reason or any(m in reason for m in missing), (key, c["name"], reason)


@needs_shared
def test_init_on_raw_frames_without_a_dbc_says_to_give_one(tmp_path):
    from typer.testing import CliRunner

    from hevval.cli import app

    log = LOGS["ev6-mf4"][0]
    res = CliRunner().invoke(app, ["init", str(log), "-o", str(tmp_path / "m.toml")])
    assert res.exit_code == 2 and "give the DBC(s) with --dbc" in res.output
    assert not (tmp_path / "m.toml").exists()


def test_init_never_replaces_a_mapping(tmp_path):
    from typer.testing import CliRunner

    from hevval.cli import app

    csv = tmp_path / "log.csv"
    csv.write_text("time_s,PackVoltage_V\n0,350\n1,351\n")
    (tmp_path / "m.toml").write_text("# mine\n")
    res = CliRunner().invoke(app, ["init", str(csv), "-o", str(tmp_path / "m.toml")])
    assert res.exit_code == 2 and "already exists" in res.output
    assert (tmp_path / "m.toml").read_text() == "# mine\n"


# -- the guesses on logs made here, where the truth is known ------------------------------------
def _pack(n=2000, sign=1, seed=0):
    """A pack of R = 0.1 ohm: V = OCV + R I with I positive when charging; the log's current is
    ``sign * I`` (sign -1: the logger counts discharge as positive)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.1
    i = 40 * np.sin(t / 3) + rng.normal(0, 5, n)
    v = 350 + 0.1 * i - 0.001 * t + rng.normal(0, 0.05, n)
    return t, sign * i, v


@pytest.mark.parametrize("sign", [1, -1])
def test_the_sign_of_the_current_comes_from_the_voltage_response(tmp_path, sign):
    t, i, v = _pack(sign=sign)
    csv = tmp_path / "log.csv"
    csv.write_text("Time_ms,PackCurrent [A],PackVoltage [V]\n"
                   + "".join(f"{a * 1000:.0f},{b!r},{c!r}\n" for a, b, c in zip(t.tolist(), i.tolist(), v.tolist())))
    sc = mg.scaffold(csv)
    by = {g.channel: g for g in sc.guesses}
    assert by["battery.current"].sign == sign and by["battery.voltage"].sign == 1
    assert sc.time == {"source": "Time_ms", "unit": "ms", "why": sc.time["why"]}
    from hevval import ingest

    mg.write_mapping(csv, tmp_path / "m.toml")
    run = ingest.read(csv, mapping=tmp_path / "m.toml", rate=10.0)
    # read back through the scaffold, the current is hevval's: positive when charging
    slope = np.polyfit(run["battery.current"], run["battery.voltage"], 1)[0]
    assert slope == pytest.approx(0.1, rel=0.05)


@pytest.mark.parametrize("unit,factor", [("m/s", 1.0), ("km/h", 3.6)])
def test_a_unitless_speed_gets_the_unit_its_magnitudes_allow(tmp_path, unit, factor):
    # an urban cycle in m/s: up to 15 m/s, about 1.9 m/s^2 at most (an unhurried cycle in km/h could
    # pass for m/s: the magnitudes decide only where they can)
    t = np.arange(0, 600, 0.1)
    v = 15 * np.clip(np.sin(t / 8), 0, None)
    src = mg.Source("VehSpd", "", t, v * factor)
    assert mg._speed_unit(src)[0] == unit


def test_states_and_percent_torques_are_not_guessed_as_signals():
    t = np.arange(100.0)
    srcs = [mg.Source("EEC1.EngTorqueMode", "", t, t), mg.Source("ActualEnginePercentTorque", "%", t, t),
            mg.Source("Motor_Current", "A", t, t), mg.Source("BMS.SOC", "%", t, t)]
    got = {g.channel: g.source.name for g in mg._guesses(srcs)}
    assert got == {"battery.soc": "BMS.SOC"}  # a motor's current is not the pack's


def test_words_split_the_names_loggers_use():
    assert mg.words("EEC1.EngSpeed")[:3] == ["eec", "eng", "speed"]
    assert mg.words("REESSCurrent")[:2] == ["reess", "current"]
    assert mg.words("S01PID0C_EngineRPM")[-3:-1] == ["engine", "rpm"]
    assert "stateofcharge" in mg.words("StateOfCharge")
    assert mg.unit_in_name("Speed [km/h]") == "km/h" and mg.unit_in_name("Speed_kmh") == "km/h"
    assert mg.unit_in_name("Speed") == ""


@settings(max_examples=60, deadline=None)
@given(names=st.lists(st.text(min_size=1, max_size=30), min_size=1, max_size=6, unique=True))
def test_any_source_names_give_a_mapping_that_loads(names, tmp_path_factory):
    # hostile headers (quotes, backslashes, control characters, unicode) still give valid TOML that
    # hevval's own mapping loader accepts, naming exactly the sources it guessed
    from hevval.ingest import mapping as mapping_mod

    t = np.arange(50.0)
    srcs = [mg.Source(n, "", t, np.sin(t + k)) for k, n in enumerate(names)]
    srcs.append(mg.Source("Pack Voltage [V]", "V", t, 350 + np.sin(t)))
    sc = mg.Scaffold(Path("log.csv"), ".csv", srcs, mg._guesses(srcs), {"source": "t", "unit": "s", "why": "test"})
    d = tmp_path_factory.mktemp("h")
    (d / "m.toml").write_text(mg.mapping_text(sc, d))
    m = mapping_mod.load(d / "m.toml")
    assert sorted(c.source for c in m.channels) == sorted(g.source.name for g in sc.guesses)
