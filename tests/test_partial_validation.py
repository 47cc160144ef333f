"""Validation that fits the vehicle and the log in hand (issue 9, items 7-10):
``--checks``, partial vehicle directories, ``--soc0 VALUE|ocv`` and "nothing validated"."""

import json
import re
import shutil

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import brentq

from conftest import ROOT, SAMPLE, SAMPLE_CSV
from hevval.validation.checks import CHECKS, select
from hevval.core.errors import HevvalInputError
from hevval.models import battery
from hevval.models.params import SECTIONS, load_vehicle
from hevval.core.run import Run
from hevval.validation.pipeline import validate

BUS = ROOT / "datasets" / "vehicles" / "reference_bus"


def _partial_vehicle(tmp_path, sections, drop=()):
    """A vehicle directory with only ``sections`` of the reference bus (and their map files),
    without the keys in ``drop`` (``"battery.soc_min"``)."""
    import tomllib

    doc = tomllib.loads((BUS / "vehicle.toml").read_text())
    d = tmp_path / ("veh_" + "_".join(sections))
    d.mkdir()
    lines = [f'name = "{d.name}"']
    for s in sections:
        lines.append(f"[{s}]")
        for k, v in doc[s].items():
            if f"{s}.{k}" in drop:
                continue
            if isinstance(v, str):
                if (BUS / v).is_file():
                    shutil.copy(BUS / v, d / v)
                v = f'"{v}"'
            elif isinstance(v, bool):
                v = str(v).lower()
            lines.append(f"{k} = {v}")
    (d / "vehicle.toml").write_text("\n".join(lines) + "\n")
    return d


# -- 7: --checks -------------------------------------------------------------------------

def test_checks_option_runs_only_those_and_evaluates_only_their_gates(cli, tmp_path):
    g = tmp_path / "g.toml"
    # an impossible gate on a check that is not selected: it must not be evaluated
    g.write_text("[battery_voltage]\nr2 = { min = 0.5 }\n[soc]\nr2 = { min = 0.5 }\n"
                 "[fuel_rate]\nrmse = { max = 0.0 }\n")
    code, out, err = cli("validate", SAMPLE, "--gates", g, "--checks", "soc,battery_voltage",
                         "--json", tmp_path / "o.json")
    assert code == 0, out + err
    doc = json.loads((tmp_path / "o.json").read_text())
    assert [c["name"] for c in doc["checks"]] == ["battery_voltage", "soc"]  # Table 2 order
    assert {x["check"] for x in doc["gates"]} == {"battery_voltage", "soc"}
    assert "fuel_rate" not in out
    code, out, _ = cli("validate", SAMPLE, "--gates", g)  # all checks: the fuel_rate gate fails
    assert code == 1 and "fuel_rate" in out


def test_checks_option_unknown_name_is_exit_2(cli):
    code, out, err = cli("validate", SAMPLE, "--checks", "battery_voltage,bogus")
    assert code == 2 and "bogus" in err and "battery_voltage" in err and "Traceback" not in err
    with pytest.raises(HevvalInputError, match="bogus"):
        select(["bogus"])
    assert select(None) == CHECKS and select(" , ") == CHECKS


# -- 8: partial vehicles -------------------------------------------------------------------

@pytest.mark.parametrize("sections", [("battery",), ("engine",), ("body",), ("battery", "motor")])
def test_partial_vehicle_runs_the_checks_it_can(tmp_path, sample_run, sections):
    veh = load_vehicle(_partial_vehicle(tmp_path, sections))
    for s in SECTIONS:
        assert (getattr(veh, s) is None) == (s not in sections)
    res = validate(sample_run, veh)
    for c in res.checks:
        lacking = [s for s in c.check.needs if s not in sections]
        if lacking:
            assert c.status == "skipped" and c.reason == "vehicle has no " + ", ".join(f"[{s}]" for s in lacking)
        else:
            assert c.status == "ok", (c.name, c.reason)
    ran = {c.name for c in res.checks if c.status == "ok"}
    expected = {"battery": {"battery_voltage", "soc"}, "engine": {"fuel_rate"}, "body": {"vehicle_speed"}}
    assert ran == set().union(*(expected.get(s, set()) for s in sections)) | (
        {"battery_current"} if {"battery", "motor"} <= set(sections) else set())


def test_partial_vehicle_metrics_equal_the_full_vehicles(tmp_path, sample_run, vehicle):
    part = validate(sample_run, load_vehicle(_partial_vehicle(tmp_path, ("battery",))))
    full = validate(sample_run, vehicle)
    assert part.check("battery_voltage").metrics == full.check("battery_voltage").metrics


def test_vehicle_without_any_section_is_refused(tmp_path):
    (tmp_path / "vehicle.toml").write_text('name = "nothing"\n')
    with pytest.raises(HevvalInputError, match="no subsystem section"):
        load_vehicle(tmp_path)


def test_simulator_only_keys_are_required_only_by_simulate(tmp_path, cli, sample_run):
    from hevval.sim.simulate import setup

    sim_sections = ("plant", "driver", "hcu", "shift", "ecms")  # the simulator's own, kept as they are
    d = _partial_vehicle(tmp_path, SECTIONS + sim_sections,
                         drop=("battery.soc_min", "amt.sync_speed_window_rpm", "motor.torque_limits"))
    veh = load_vehicle(d)
    assert veh.battery.soc_min is None and veh.motor.max_torque is None
    res = validate(sample_run, veh)
    assert all(c.status == "ok" for c in res.checks)
    with pytest.raises(HevvalInputError, match=re.escape("[motor] torque_limits, [battery] soc_min, "
                                                         "[amt] sync_speed_window_rpm")):
        setup(veh)
    code, out, err = cli("simulate", "--cycle", "ctcbc", "--vehicle", d, "-o", tmp_path / "o.csv")
    assert code == 2 and "[battery] soc_min" in err and not (tmp_path / "o.csv").exists()
    with pytest.raises(HevvalInputError, match=re.escape("the simulator needs [engine], [motor]")):
        setup(load_vehicle(_partial_vehicle(tmp_path, ("battery",))))


# -- 9: --soc0 ----------------------------------------------------------------------------

@pytest.mark.parametrize("current", [0.0, -85.0, 40.0])
def test_soc0_ocv_inverts_eq_8_as_brentq_does(vehicle, current):
    from hevval.validation.initial import soc_from_voltage

    p = vehicle.battery
    rng = np.random.default_rng(9)
    for soc in rng.uniform(p.soc[0] + 1e-3, p.soc[-1] - 1e-3, 25):
        v = float(battery.terminal_voltage(current, soc, p))
        ref = brentq(lambda s: float(battery.terminal_voltage(current, s, p)) - v, p.soc[0], p.soc[-1], xtol=1e-14)
        assert soc_from_voltage(v, current, p) == pytest.approx(ref, abs=1e-10)
        assert ref == pytest.approx(soc, abs=1e-9)


def test_soc0_ocv_out_of_table_or_not_invertible_is_refused(vehicle):
    from dataclasses import replace

    from hevval.validation.initial import soc_from_voltage

    p = vehicle.battery
    with pytest.raises(HevvalInputError, match="outside"):
        soc_from_voltage(float(p.ocv[-1]) + 5.0, 0.0, p)
    flat = replace(p, ocv=np.full_like(p.ocv, 330.0))
    with pytest.raises(HevvalInputError, match="does not rise"):
        soc_from_voltage(330.0, 0.0, flat)


def _model_run(vehicle, soc0=0.55):
    p = vehicle.battery
    t = np.arange(0, 300, 0.05)
    i = 40 * np.sin(t / 10)  # starts at rest: I(0) = 0
    soc = battery.soc_from_current(t, i, soc0, p)
    return Run.from_arrays(t, {"battery.current": i, "battery.voltage": battery.terminal_voltage(i, soc, p),
                               "battery.soc": soc})


def test_soc0_ocv_lets_battery_voltage_run_without_a_soc_channel(vehicle):
    full = _model_run(vehicle)
    run = Run.from_arrays(full.t, {k: full[k] for k in ("battery.current", "battery.voltage")})
    res = validate(run, vehicle, checks=select("battery_voltage,soc"), soc0="ocv")
    bv, soc = res.check("battery_voltage"), res.check("soc")
    assert bv.status == "ok" and bv.metrics.r2 == pytest.approx(1, abs=1e-12) and bv.metrics.rmse < 1e-9
    assert soc.status == "skipped" and soc.reason == "missing channel(s): battery.soc"
    (given,) = res.initial
    assert given.channel == "battery.soc" and given.value == pytest.approx(0.55, abs=1e-12)
    # without --soc0 the check cannot run
    assert validate(run, vehicle, checks=select("battery_voltage")).check("battery_voltage").status == "skipped"


def test_soc0_value_replaces_the_measured_initial_soc(vehicle):
    run = _model_run(vehicle)
    exact = validate(run, vehicle, checks=select("battery_voltage"))
    off = validate(run, vehicle, checks=select("battery_voltage"), soc0=0.45)
    assert exact.check("battery_voltage").metrics.rmse < 1e-9
    assert off.check("battery_voltage").metrics.rmse > 1.0  # 10 % SOC off on a ~60 V/SOC pack
    assert off.initial[0].value == 0.45


def test_soc0_cli(cli, tmp_path):
    df = pd.read_csv(SAMPLE_CSV, skiprows=1).drop(columns=["battery.soc"])  # line 1: "# start_time=..."
    p = tmp_path / "run.csv"
    df.to_csv(p, index=False)
    code, out, err = cli("validate", p, "--checks", "battery_voltage", "--soc0", "ocv", "--json", tmp_path / "o.json")
    assert code == 0, out + err
    doc = json.loads((tmp_path / "o.json").read_text())
    assert doc["initial"][0]["channel"] == "battery.soc" and 0 < doc["initial"][0]["value"] < 1
    assert "initial battery.soc" in out
    for bad in ("1.5", "full", "-0.1"):
        code, out, err = cli("validate", p, "--soc0", bad)
        assert code == 2 and "--soc0" in err and "Traceback" not in err


# -- 10: nothing validated ------------------------------------------------------------------

def _skipped_everything(tmp_path):
    p = tmp_path / "run.csv"
    t = np.arange(200) / 20
    pd.DataFrame({"t": t, "battery.current": np.ones(200)}).to_csv(p, index=False)
    return p


@pytest.mark.parametrize("on_skipped", ["fail", "ignore"])
def test_every_check_skipped_exits_1_even_when_ignored(cli, tmp_path, on_skipped):
    import xml.etree.ElementTree as ET

    p = _skipped_everything(tmp_path)
    g = tmp_path / "g.toml"
    g.write_text(f'on_skipped = "{on_skipped}"\n[battery_voltage]\nr2 = {{ min = 0.5 }}\n')
    outs = {k: tmp_path / f"o.{k}" for k in ("json", "html", "xml")}
    code, out, err = cli("validate", p, "--gates", g, "--json", outs["json"], "--html", outs["html"],
                         "--junit", outs["xml"])
    assert code == 1
    assert "nothing was validated" in out
    doc = json.loads(outs["json"].read_text())
    assert doc["passed"] is False and doc["nothing_validated"].startswith("nothing was validated")
    assert "nothing was validated" in outs["html"].read_text()
    root = ET.parse(outs["xml"]).getroot()
    fails = [f.get("message") for f in root.iter("failure")]
    assert any("nothing was validated" in m for m in fails)


def test_nothing_validated_when_no_gate_applies(cli, tmp_path, sample_run, vehicle):
    g = tmp_path / "g.toml"
    g.write_text('on_skipped = "ignore"\n[fuel_rate]\nr2 = { min = 0.1 }\n')
    code, out, _ = cli("validate", SAMPLE, "--gates", g, "--gates-only", "--checks", "battery_voltage")
    assert code == 1 and "nothing was validated: no gate was evaluated" in out
    code, out, _ = cli("validate", SAMPLE, "--gates", g, "--checks", "battery_voltage")  # merged over the defaults
    assert code == 0 and "all 5 gates passed" in out
    res = validate(sample_run, vehicle)  # no gates at all
    assert not res.passed and res.nothing_validated.startswith("nothing was validated")
