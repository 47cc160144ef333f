"""Nothing forgiven silently (issue 20, item 4): every unknown table or key in a mapping,
vehicle or gate file is exit 2 naming it and the nearest valid key, through one mechanism
(:func:`hevval.core.schema.check_keys`); a channel name one typo from a canonical one is
refused unless declared custom."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st
from typer.testing import CliRunner

from conftest import ROOT
from hevval import ingest
from hevval.cli import app
from hevval.core.channels import CHANNELS
from hevval.core.errors import HevvalInputError
from hevval.ingest import mapping as mp
from hevval.metrics.gates import load_gates
from hevval.models.params import load_vehicle

BEV = ROOT / "datasets" / "realdata" / "motives_bev"
CSV = BEV / "10_NYCC_1.csv.gz"
GOOD = ('[time]\nsource = "Time"\nunit = "datetime"\n[channels]\n'
        '"battery.voltage" = { source = "REESSVoltage", unit = "V" }\n')


def _mapping(tmp_path, text) -> Path:
    p = tmp_path / "m.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, named, meant", [
    (GOOD.replace('unit = "datetime"', 'unit = "datetime"\nrate = 20'), "[time] unknown key 'rate'", "'rate_hz'"),
    (GOOD.replace('unit = "datetime"', 'unit = "datetime"\ntz = "UTC"'), "[time] unknown key 'tz'", "'timezone'"),
    (GOOD.replace('unit = "datetime"', 'unit = "datetime"\nduplicate = "first"'), "unknown key 'duplicate'",
     "'duplicates'"),
    (GOOD.replace("[channels]", "[channel]"), "unknown table [channel]", "[channels]"),
    (GOOD + '[can.isotp]\npair = [[0x7E4, 0x7EC]]\n', "[can.isotp] unknown key 'pair'", "'pairs'"),
    (GOOD + '[can]\ndbcs = ["a.dbc"]\n', "[can] unknown key 'dbcs'", "'dbc'"),
    (GOOD + '[mcap]\ntopic = ["/a"]\n', "[mcap] unknown key 'topic'", "'topics'"),
    (GOOD.replace('unit = "V" }', 'unit = "V", sgn = -1 }'), "unknown key 'sgn'", "'sign'"),
    (GOOD.replace("[time]", "[tiem]"), "unknown table [tiem]", "[time]"),
])
def test_unknown_mapping_key_is_exit_2_naming_it_and_the_nearest(tmp_path, text, named, meant):
    m = _mapping(tmp_path, text)
    with pytest.raises(HevvalInputError, match="did you mean") as e:
        mp.load(m)
    assert e.value.path == str(m) and named in e.value.what and f"did you mean {meant}?" in e.value.what
    res = CliRunner().invoke(app, ["validate", str(CSV), "--mapping", str(m)])
    assert res.exit_code == 2 and named in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_channel_one_typo_from_canonical_is_refused_unless_custom(tmp_path):
    text = GOOD + '"battery.curent" = { source = "REESSCurrent", unit = "A" }\n'
    with pytest.raises(HevvalInputError, match="'battery.curent' is one typo from the canonical 'battery.current'"):
        mp.load(_mapping(tmp_path, text))
    # swapped letters are one typo too
    with pytest.raises(HevvalInputError, match="canonical 'vehicle.speed'"):
        mp.load(_mapping(tmp_path, GOOD + '"vehicle.seped" = { source = "DAActualSpeed", unit = "km/h" }\n'))
    m = _mapping(tmp_path, text.replace('unit = "A" }', 'unit = "A", custom = true }'))
    run = ingest.read(CSV, mapping=m)
    assert "battery.curent" in run and "battery.current" not in run  # what was asked for, said out loud
    with pytest.raises(HevvalInputError, match="custom = true, but 'battery.voltage' is a canonical channel"):
        mp.load(_mapping(tmp_path, GOOD.replace('unit = "V" }', 'unit = "V", custom = true }')))
    # a name of one's own far from every canonical one needs no declaration
    assert mp.load(_mapping(tmp_path, GOOD + '"dyno.roller_force" = { source = "REESSCurrent" }\n'))


def _vehicle(tmp_path, edit) -> Path:
    d = tmp_path / "bus"
    shutil.copytree(ROOT / "datasets" / "vehicles" / "reference_bus", d)
    toml = d / "vehicle.toml"
    toml.write_text(edit(toml.read_text()))
    return d


@pytest.mark.parametrize("old, new, named, meant", [
    ("road_load_A_N = ", "road_load_a_N = ", "[body] unknown key 'road_load_a_N'", "'road_load_A_N'"),
    ("[body]", "[bdy]", "unknown table [bdy]", "[body]"),
    ("mu_kp = ", "mu_kpp = ", "[hcu] unknown key 'mu_kpp'", "'mu_kp'"),  # a simulator key
    ("hysteresis_V = ", "hysteresis_v = ", "[battery] unknown key 'hysteresis_v'", "'hysteresis_V'"),
    ('name = "reference_bus"', 'nmae = "reference_bus"', "unknown key 'nmae'", "'name'"),
])
def test_unknown_vehicle_key_is_exit_2_naming_it_and_the_nearest(tmp_path, old, new, named, meant):
    d = _vehicle(tmp_path, lambda t: t.replace(old, new, 1))
    with pytest.raises(HevvalInputError) as e:
        load_vehicle(d)
    assert named in e.value.what and f"did you mean {meant}?" in e.value.what, e.value.what
    res = CliRunner().invoke(app, ["validate", str(ROOT / "datasets" / "bench" / "ctcbc_bench.mcap"),
                                   "--vehicle", str(d)])
    assert res.exit_code == 2 and named in res.stderr


@pytest.mark.parametrize("text, named, meant", [
    ('onskipped = "ignore"\n', "unknown key 'onskipped'", "'on_skipped'"),
    ("[battery_voltag]\nr2 = { min = 0.5 }\n", "unknown check [battery_voltag]", "[battery_voltage]"),
    ("[soc]\nr3 = { min = 0.5 }\n", "[soc] unknown metric 'r3'", "'r2'"),
    ("[defualt]\nr2 = { min = 0.5 }\n", "unknown check [defualt]", "[default]"),
])
def test_unknown_gate_key_is_exit_2_naming_it_and_the_nearest(tmp_path, text, named, meant):
    from hevval.validation.checks import BY_NAME

    g = tmp_path / "g.toml"
    g.write_text(text)
    with pytest.raises(HevvalInputError) as e:
        load_gates(g, set(BY_NAME))
    assert named in e.value.what and f"did you mean {meant}?" in e.value.what, e.value.what


def test_every_shipped_file_passes_the_key_check():
    """The shipped vehicles, gates and mappings (and the test data's) use only valid keys."""
    for d in (ROOT / "datasets" / "vehicles").iterdir():
        load_vehicle(d)
    load_gates(ROOT / "datasets" / "gates" / "default.toml")
    for m in [*ROOT.glob("datasets/**/*.toml"), *ROOT.glob("tests/data/**/*.toml")]:
        if m.name not in ("vehicle.toml", "default.toml"):
            mp.load(m)


TIME_KEYS = ("source", "unit", "rate_hz", "timezone", "duplicates")


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(TIME_KEYS), st.integers(0, 40), st.sampled_from("abcdefghijklmnopqrstuvwxyz_"),
       st.sampled_from(["delete", "insert", "replace", "swap"]))
def test_a_typo_of_a_valid_key_is_refused_and_the_key_named(key, at, ch, how):
    """Any one-letter typo of a ``[time]`` key: refused; the key meant is the one named
    whenever no other valid key is as close to the typo."""
    from hevval.core.schema import check_keys, edit_distance

    SPEC = mp.SPEC["time"]
    assert set(SPEC) == set(TIME_KEYS)
    i = at % len(key)
    typo = {"delete": key[:i] + key[i + 1:], "insert": key[:i] + ch + key[i:],
            "replace": key[:i] + ch + key[i + 1:], "swap": key[:i] + key[i + 1:i + 2] + key[i] + key[i + 2:]}[how]
    if typo in SPEC or not typo:
        return
    with pytest.raises(HevvalInputError) as e:
        check_keys("m.toml", {"time": {typo: 1}}, mp.SPEC)
    assert f"unknown key '{typo}'" in e.value.what
    rivals = [k for k in SPEC if k != key and edit_distance(typo, k) <= edit_distance(typo, key)]
    if not rivals and len(key) >= 4:
        assert f"did you mean '{key}'?" in e.value.what, e.value.what


def test_check_keys_recurses_and_accepts_any_where_told():
    from hevval.core.schema import ANY, check_keys, edit_distance, nearest

    spec = {"can": {"buses": {ANY: None}, "isotp": {"pairs": None}}}
    check_keys("m", {"can": {"buses": {"can0": "pt", "whatever": "x"}, "isotp": {"pairs": []}}}, spec)
    with pytest.raises(HevvalInputError, match=r"\[can.isotp\] unknown key 'pars'"):
        check_keys("m", {"can": {"isotp": {"pars": []}}}, spec)
    assert nearest("j1939_sa", ["j1939", "j1939_source_address"]) == "j1939_source_address"  # an abbreviation
    assert edit_distance("battery.curent", "battery.current") == 1 and edit_distance("ab", "ba") == 1
