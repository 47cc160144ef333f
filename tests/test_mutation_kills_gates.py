"""Tests that kill mutants of hevval/metrics/gates.py that the other tests let survive:
the closed bounds, NaN, skipped checks, merging with [default], and every refusal of a
malformed gate file (each naming the file and the table)."""

import math

import pytest

from hevval.core.errors import HevvalInputError
from hevval.metrics.fit import FitMetrics
from hevval.metrics.gates import FAIL, PASS, SKIP, Bound, GateSet, evaluate, load_gates


def _metrics(**kw):
    vals = dict(n=100, slope=1.0, offset=0.0, bias=0.0, r2=0.9, sdfe=1.0, rmse=1.0, fit_percent=80.0,
                max_abs_error=2.0, lag_s=0.0, coverage=1.0, reason=None)
    vals.update(kw)
    return FitMetrics(**vals)


def _gates(tmp_path, text, known=None):
    p = tmp_path / "g.toml"
    p.write_text(text)
    return load_gates(p, known)


def test_bounds_are_closed(tmp_path):
    g = _gates(tmp_path, "[soc]\nslope = [0.9, 1.1]\nr2 = { min = 0.6 }\nsdfe = { max = 2.0 }\n")
    def verdicts(**kw):
        return {r.metric: r.status for r in evaluate(g, "soc", _metrics(**kw))}

    assert verdicts(slope=0.9, r2=0.6, sdfe=2.0) == {"slope": PASS, "r2": PASS, "sdfe": PASS}
    assert verdicts(slope=1.1) ["slope"] == PASS
    assert verdicts(slope=0.8999999, r2=0.5999999, sdfe=2.0000001) == {"slope": FAIL, "r2": FAIL, "sdfe": FAIL}
    assert verdicts(slope=1.1000001)["slope"] == FAIL


def test_nan_fails_and_says_why(tmp_path):
    g = _gates(tmp_path, "[soc]\nr2 = { min = 0.6 }\n")
    (r,) = evaluate(g, "soc", _metrics(r2=math.nan, reason="simulation is constant: R^2 is undefined"))
    assert r.status == FAIL and math.isnan(r.value)
    assert r.message == "r2 = nan, gate r2 >= 0.6 (simulation is constant: R^2 is undefined)"
    (r,) = evaluate(g, "soc", _metrics(r2=0.7))
    assert r.message == "r2 = 0.7, gate r2 >= 0.6" and (r.min, r.max, r.value) == (0.6, None, 0.7)


@pytest.mark.parametrize("policy, status", [("fail", FAIL), ("ignore", SKIP)])
def test_a_skipped_check_fails_its_gates_unless_ignored(tmp_path, policy, status):
    g = _gates(tmp_path, f'on_skipped = "{policy}"\n[soc]\nslope = [0.9, 1.1]\n')
    assert g.on_skipped == policy
    (r,) = evaluate(g, "soc", None, "missing channel(s): battery.soc")
    assert (r.status, r.value) == (status, None)
    assert r.message == "check skipped (missing channel(s): battery.soc); gate 0.9 <= slope <= 1.1 not evaluated"


def test_default_applies_where_a_check_does_not_set_the_metric(tmp_path):
    g = _gates(tmp_path, "[default]\nr2 = { min = 0.6 }\nslope = [0.8, 1.2]\n[soc]\nr2 = { min = 0.9 }\n")
    soc = {b.metric: b for b in g.for_check("soc")}
    assert soc["r2"] == Bound("soc", "r2", 0.9, None) and soc["slope"] == Bound("soc", "slope", 0.8, 1.2)
    assert {b.metric: (b.check, b.min) for b in g.for_check("fuel_rate")} == {"r2": ("fuel_rate", 0.6),
                                                                           "slope": ("fuel_rate", 0.8)}
    assert g.source == str(tmp_path / "g.toml") and g.on_skipped == FAIL
    assert GateSet({}, {}).for_check("soc") == []


def test_describe():
    assert Bound("c", "slope", 0.9, 1.1).describe() == "0.9 <= slope <= 1.1"
    assert Bound("c", "r2", 0.6, None).describe() == "r2 >= 0.6"
    assert Bound("c", "sdfe", None, 2.5).describe() == "sdfe <= 2.5"


def test_bounds_accept_integers_and_equal_ends(tmp_path):
    g = _gates(tmp_path, "[soc]\nslope = [1, 1]\nsdfe = { max = 3 }\n")
    b = {x.metric: x for x in g.for_check("soc")}
    assert (b["slope"].min, b["slope"].max, b["sdfe"].max) == (1.0, 1.0, 3.0)
    assert all(isinstance(v, float) for v in (b["slope"].min, b["slope"].max, b["sdfe"].max))


@pytest.mark.parametrize("text, msg", [
    ("[soc]\nbogus = { min = 1 }\n", "[soc] unknown metric 'bogus'"),
    ("[soc]\nslope = [0.9, 1.0, 1.1]\n", "[soc] slope: give [min, max]"),
    ("[soc]\nslope = [0.9]\n", "[soc] slope: give [min, max]"),
    ("[soc]\nslope = {}\n", "[soc] slope: give [min, max]"),
    ("[soc]\nslope = { min = 0.9, high = 1.1 }\n", "[soc] slope: give [min, max]"),
    ("[soc]\nslope = 1.0\n", "[soc] slope: give [min, max]"),
    ("[soc]\nslope = [true, 1.1]\n", "expected a finite number"),
    ("[soc]\nslope = { max = \"1.1\" }\n", "expected a finite number"),
    ("[soc]\nslope = [1.1, 0.9]\n", "[soc] slope: min 1.1 is above max 0.9"),
    ('on_skipped = "pass"\n', "on_skipped must be 'fail' or 'ignore'"),
    ("soc = 3\n", "'soc' must be a table"),
    ("[socc]\nr2 = { min = 0.5 }\n", "unknown check [socc] (known: battery_voltage, soc)"),
])
def test_malformed_gate_files_are_refused_naming_file_and_table(tmp_path, text, msg):
    with pytest.raises(HevvalInputError) as e:
        _gates(tmp_path, text, {"soc", "battery_voltage"})
    assert msg in str(e.value) and "g.toml" in str(e.value)


def test_unknown_checks_are_accepted_without_a_list_of_known_ones(tmp_path):
    g = _gates(tmp_path, "[default]\nr2 = { min = 0.5 }\n[socc]\nr2 = { min = 0.7 }\n")
    assert g.bounds["socc"]["r2"].min == 0.7 and "default" not in g.bounds
    g = _gates(tmp_path, "[default]\nr2 = { min = 0.5 }\n", {"soc"})  # [default] is never a check
    assert g.default["r2"].min == 0.5


def test_every_gate_of_a_skipped_check_is_reported_with_its_bounds(tmp_path):
    g = _gates(tmp_path, "[soc]\nslope = [0.9, 1.1]\nr2 = { min = 0.6 }\n")
    rs = evaluate(g, "soc", None, "vehicle has no [battery]")
    assert [(r.metric, r.min, r.max, r.status) for r in rs] == [("slope", 0.9, 1.1, FAIL), ("r2", 0.6, None, FAIL)]


def test_an_evaluated_gate_reports_its_bounds_and_no_unrelated_reason(tmp_path):
    g = _gates(tmp_path, "[soc]\nslope = { min = 0.9, max = 1.1 }\n")
    # the reason explains NaN metrics (here R^2); it does not belong to a finite slope
    (r,) = evaluate(g, "soc", _metrics(slope=1.0, r2=math.nan, reason="simulation is constant: R^2 is undefined"))
    assert (r.min, r.max, r.status) == (0.9, 1.1, PASS) and r.message == "slope = 1, gate 0.9 <= slope <= 1.1"


def test_refusals_list_what_is_known_and_say_what_the_file_is(tmp_path):
    with pytest.raises(HevvalInputError, match=r"known: slope, offset, bias, r2, sdfe, rmse, fit_percent.*total_fuel"):
        _gates(tmp_path, "[soc]\nbogus = { min = 1 }\n")
    with pytest.raises(HevvalInputError, match="not a valid TOML gate file"):
        _gates(tmp_path, "[soc\n")
    with pytest.raises(HevvalInputError, match="gate file not found"):
        load_gates(tmp_path / "none.toml")
