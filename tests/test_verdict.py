"""Issue 19's acceptance: a verdict that can say "wrong".

Errors are put into the models' output (never into the data or the bound), on the shipped bench
run and on the real BEV logs of ``../shared/realdata``: a constant bias of twice each check's bias
bound fails that check on ``bias`` and half of it changes nothing; a fuel model 5 % (and 10 %)
high fails on the cycle's fuel total; NaN on a check's worst 1 % of samples fails on coverage and
says where; the unmodified runs pass.  The bounds are read from the shipped gate file, whose
derivation from the paper ``tests/test_gates_table3.py`` checks."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, SAMPLE
from hevval.validation import checks as C
from hevval.validation.pipeline import load_gate_set, validate

SHARED_BEV = ROOT.parent / "shared" / "realdata" / "motives-bev-dyno"
BEV_MAPPING = ROOT / "datasets" / "realdata" / "motives_bev" / "mapping.toml"
BEV_VEHICLE = ROOT / "datasets" / "vehicles" / "motives_bev"
#: the Table 5 energies of battery_current are tighter than its Table 3 bias bound (docs/validate.md)
ENERGY_TOTALS = ("total_energy_stored", "total_energy_drawn")


@pytest.fixture(scope="module")
def bench(vehicle):
    from hevval import ingest

    run = ingest.read(SAMPLE)
    gates = load_gate_set()
    return run, vehicle, gates, validate(run, vehicle, gates)


def _bound(gates, check: str, metric: str = "bias", result=None) -> float:
    """A symmetric bound's half width for ``result`` (a relative bound: of its measured mean)."""
    (b,) = [b for b in gates.for_check(check) if b.metric == metric]
    lo, hi = b.limits(float("nan") if result is None else result.check(check).metrics.mean_x)
    assert lo == -hi and hi > 0
    return hi


def _checks_with(name: str, change, checks=C.CHECKS) -> tuple:
    """``checks`` with the model of ``name`` replaced by ``change(y, x)`` of its output y and inputs x."""
    out = []
    for c in checks:
        if c.name == name:
            model = c.model
            c = replace(c, model=lambda x, v, model=model: change(np.asarray(model(x, v), dtype=float), x))
        out.append(c)
    return tuple(out)


def _states(result) -> dict:
    return {k: (v.state, v.failed) for k, v in result.verdict.checks.items()}


# -- the shipped bench run ---------------------------------------------------------------------

def test_the_unmodified_sample_passes_every_gate(bench):
    run, vehicle, gates, base = bench
    assert base.passed and len(base.gates) == 33 and not base.failed_gates
    assert {g.metric for g in base.gates} >= {"bias", "coverage", "total_fuel", "total_energy_stored"}


@pytest.mark.parametrize("sign", [1, -1])
@pytest.mark.parametrize("name", [c.name for c in C.CHECKS])
def test_twice_the_bias_bound_fails_that_check_on_bias(bench, name, sign):
    run, vehicle, gates, base = bench
    bias = 2 * sign * _bound(gates, name, result=base)
    r = validate(run, vehicle, gates, checks=_checks_with(name, lambda y, x: y + bias))
    assert not r.passed
    assert r.verdict.checks[name].state == "fail" and "bias" in r.verdict.checks[name].failed
    assert r.check(name).metrics.bias == pytest.approx(base.check(name).metrics.bias + bias, rel=1e-9)
    # slope, R^2 and SDFE cannot see it
    for m in ("slope", "r2", "sdfe"):
        assert getattr(r.check(name).metrics, m) == pytest.approx(getattr(base.check(name).metrics, m), rel=1e-9)
    others = {k: v for k, v in _states(r).items() if k != name}
    assert others == {k: v for k, v in _states(base).items() if k != name}


@pytest.mark.parametrize("sign", [1, -1])
@pytest.mark.parametrize("name", [c.name for c in C.CHECKS])
def test_half_the_bias_bound_leaves_the_verdict(bench, name, sign):
    run, vehicle, gates, base = bench
    bias = 0.5 * sign * _bound(gates, name, result=base)
    r = validate(run, vehicle, gates, checks=_checks_with(name, lambda y, x: y + bias))
    if name != "battery_current":
        assert r.passed and _states(r) == _states(base)
        return
    # A finding, not a pass: on battery_current half the Table 3 bias bound (1.0 A on a +-40 A signal)
    # moves the energy stored by +4.5 / -3.2 points (to +3.2 % / -4.5 %) and fails Table 5's tighter
    # energy gates (1.95 %, 4.5 %); the bias gate itself and every fit gate still pass.
    failed = set(r.verdict.checks[name].failed)
    assert "bias" not in failed and failed and failed <= set(ENERGY_TOTALS)


@pytest.mark.parametrize("name", [c.name for c in C.CHECKS])
def test_the_cli_exits_1_naming_the_check_and_bias(cli, monkeypatch, bench, name):
    run, vehicle, gates, base = bench
    bias = 2 * _bound(gates, name, result=base)
    changed = _checks_with(name, lambda y, x: y + bias)
    monkeypatch.setattr(C, "CHECKS", changed)
    monkeypatch.setattr(C, "BY_NAME", {c.name: c for c in changed})
    code, out, err = cli("validate", SAMPLE)
    assert code == 1, out + err
    assert f"  {name}: bias = " in out and "gates failed" in out


@pytest.mark.parametrize("factor", [1.05, 1.10])
def test_a_fuel_model_a_few_percent_high_fails_on_the_fuel_total(bench, factor):
    """The paper's own fuel error is 1.3 % (Table 5); the per-sample slope gate (0.91..1.09) lets a
    model 5 % high through, the cycle total does not (10 %: a survivor of the last mutation round)."""
    run, vehicle, gates, base = bench
    r = validate(run, vehicle, gates, checks=_checks_with("fuel_rate", lambda y, x: factor * y))
    fuel = r.check("fuel_rate")
    assert "total_fuel" in r.verdict.checks["fuel_rate"].failed and not r.passed
    (tot,) = [t for t in fuel.totals if t.name == "total_fuel"]
    base_tot = next(t for t in base.check("fuel_rate").totals if t.name == "total_fuel")
    assert tot.simulated == pytest.approx(factor * base_tot.simulated, rel=1e-12)
    assert tot.error_percent == pytest.approx(100 * (factor * (1 + base_tot.error_percent / 100) - 1), rel=1e-9)
    if factor == 1.05:
        slope = next(g for g in r.gates if g.check == "fuel_rate" and g.metric == "slope")
        assert slope.status == "pass"  # what let it through before


def test_the_cli_exits_1_on_the_fuel_total_for_a_fuel_model_5_percent_high(cli, monkeypatch):
    changed = _checks_with("fuel_rate", lambda y, x: 1.05 * y)
    monkeypatch.setattr(C, "CHECKS", changed)
    monkeypatch.setattr(C, "BY_NAME", {c.name: c for c in changed})
    code, out, err = cli("validate", SAMPLE)
    assert code == 1, out + err
    assert "  fuel_rate: total_fuel = " in out and "fuel_rate: slope =" not in out


def _worst(result, name: str, share: float = 0.01) -> tuple[np.ndarray, int]:
    """Grid indices that hide a check's worst-fitting ``share`` of its scored samples (largest
    |sim - exp|), and how many scored samples that is.  An output scored at its logged instants
    (``points``) loses an instant when either grid neighbour of it is NaN."""
    c = result.check(name)
    if c.points is None:
        err = np.where(c.scored, np.abs(c.simulation - c.experiment), np.nan)
    else:
        tp, xp, yp = c.points
        err = np.abs(yp - xp)
    err[~np.isfinite(err)] = -1
    k = int(math.ceil(share * np.count_nonzero(err >= 0)))
    worst = np.argsort(err)[-k:]
    if c.points is None:
        return worst, k
    i0 = np.floor((c.points[0][worst] - c.t[0]) * c.sampling.grid_hz + 1e-9).astype(int)
    return np.unique(np.concatenate([i0, np.minimum(i0 + 1, c.t.size - 1)])), k


@pytest.mark.parametrize("name", [c.name for c in C.CHECKS])
def test_nan_on_the_worst_one_percent_fails_on_coverage_and_says_where(bench, name):
    run, vehicle, gates, base = bench
    worst, k = _worst(base, name)

    def hide(y, x):
        y = y.copy()
        y[worst] = np.nan  # the check's own window is one stretch here: its grid indices
        return y

    r = validate(run, vehicle, gates, checks=_checks_with(name, hide))
    c, b = r.check(name), base.check(name)
    v = r.verdict.checks[name]
    assert v.state == "fail" and "coverage" in v.failed and not r.passed
    assert c.metrics.coverage < 0.995 and c.model_failures
    # where: the listed stretches hold the hidden samples, on the run's time axis
    assert c.model_failure_count >= k
    t_hidden = c.t[worst]
    assert min(a for a, _, _ in c.model_failures) <= t_hidden.min() + 0.1
    assert max(z for _, z, _ in c.model_failures) >= t_hidden.max() - 0.1
    # what hiding them did to the rest: a better fit that used to pass (the mutation round's survivor)
    assert c.metrics.sdfe < b.metrics.sdfe
    assert np.isfinite(c.metrics.lag_s), "the lag turned NaN"


def test_the_report_shows_where_the_model_failed(cli, monkeypatch, bench, tmp_path):
    import json

    run, vehicle, gates, base = bench
    worst, k = _worst(base, "battery_voltage")
    changed = _checks_with("battery_voltage", lambda y, x: np.where(np.isin(np.arange(y.size), worst), np.nan, y))
    monkeypatch.setattr(C, "CHECKS", changed)
    monkeypatch.setattr(C, "BY_NAME", {c.name: c for c in changed})
    code, out, err = cli("validate", SAMPLE, "--json", tmp_path / "r.json", "--junit", tmp_path / "r.xml")
    assert code == 1
    assert "battery_voltage: the model gave no value at" in out and "coverage" in out
    doc = json.loads((tmp_path / "r.json").read_text())
    c = next(c for c in doc["checks"] if c["name"] == "battery_voltage")
    assert sum(f["samples"] for f in c["model_failures"]) == len(worst)
    assert doc["verdict"]["checks"]["battery_voltage"]["state"] == "fail"
    assert "model failure: no value at" in (tmp_path / "r.xml").read_text()


# -- the real BEV logs ---------------------------------------------------------------------------

@pytest.fixture(scope="module", params=["10_NYCC_1.csv", "07_HWYFET_1.csv"])
def bev(request):
    from hevval import ingest
    from hevval.models.params import load_vehicle

    path = SHARED_BEV / request.param
    if not path.exists():
        pytest.skip("../shared/realdata not beside the checkout")
    run = ingest.read(path, mapping=BEV_MAPPING)
    vehicle = load_vehicle(BEV_VEHICLE)
    gates = load_gate_set()
    checks = C.select("battery_voltage")
    return run, vehicle, gates, checks, validate(run, vehicle, gates, checks=checks, soc0="ocv")


@pytest.mark.must_run_in_ci
def test_the_real_bev_logs_pass_and_say_wrong_when_they_are(bev):
    """Where the check applies (battery_voltage: the BEV has no engine, clutch or AMT): twice the bias
    bound fails on bias, half of it passes, NaN on the worst 1 % fails on coverage."""
    run, vehicle, gates, checks, base = bev
    assert base.passed, base.verdict.summary
    bound = _bound(gates, "battery_voltage", result=base)
    for k, ok in ((2, False), (-2, False), (0.5, True), (-0.5, True)):
        r = validate(run, vehicle, gates, checks=_checks_with("battery_voltage", lambda y, x: y + k * bound, checks),
                     soc0="ocv")
        assert r.passed is ok, (k, r.verdict.summary)
        assert ("bias" in r.verdict.checks["battery_voltage"].failed) is (not ok)
    worst, _ = _worst(base, "battery_voltage")
    r = validate(run, vehicle, gates, soc0="ocv",
                 checks=_checks_with("battery_voltage", lambda y, x: np.where(np.isin(np.arange(y.size), worst),
                                                                             np.nan, y), checks))
    assert r.verdict.checks["battery_voltage"].failed == ("coverage",)
    assert np.isfinite(r.check("battery_voltage").metrics.lag_s)
