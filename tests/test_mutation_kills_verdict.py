"""Tests that kill the survivors of the last mutation round (issue 19 item 8) that the acceptance
tests elsewhere do not already kill:

* mixed-verdict aggregation: a check with passing and failing gates fails, wherever its state is
  formed (the verdict, and a results table written before the verdict was stored);
* skip-if-done keyed by the path: a log re-recorded in place is validated again;
* the output == input check by path string: ``identify -o`` spelled otherwise than ``--base``
  (another spelling, a link, a folder inside it) is still the input;
* tau_2's interval in ``identify/battery.py``: the interval of a partial sum of log time constants.

(NaN on the worst samples and a fuel model 10 % high: ``tests/test_verdict.py``.)  Each was checked
by putting its bug in by hand and watching the test fail."""

from __future__ import annotations

import math
import shutil
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT, SAMPLE
from hevval.metrics.gates import FAIL, PASS, SKIP, GateResult
from hevval.validation import verdict as V

ECE = ROOT / "datasets" / "bench" / "ece15_bench.mcap"


# -- mixed verdicts ------------------------------------------------------------------------------

@pytest.mark.parametrize("statuses, ran, state", [
    ((PASS, FAIL), True, V.FAIL), ((FAIL, PASS), True, V.FAIL), ((PASS, PASS, FAIL, PASS), True, V.FAIL),
    ((PASS, PASS), True, V.PASS), ((), True, V.UNGATED), ((FAIL, SKIP), False, V.FAIL),
    ((SKIP, SKIP), False, V.SKIPPED), ((), False, V.SKIPPED)])
def test_a_failure_outranks_every_pass(statuses, ran, state):
    assert V.check_state(ran, statuses) == state


def test_the_verdict_of_a_result_with_mixed_gates(sample_run, vehicle):
    from hevval.validation.pipeline import load_gate_set, validate

    base = validate(sample_run, vehicle, load_gate_set())
    g = base.gates
    i = next(k for k, x in enumerate(g) if x.check == "soc" and x.metric == "r2")
    gates = g[:i] + [replace(g[i], status=FAIL, message="forced")] + g[i + 1:]
    r = replace(base, gates=gates)
    v = r.verdict
    assert v.checks["soc"].state == V.FAIL and v.checks["soc"].failed == ("r2",)
    assert all(s.state == V.PASS for k, s in v.checks.items() if k != "soc")
    assert not v.passed and v.failed_gates == (gates[i],) and "soc.r2" in v.summary


def test_an_old_results_table_is_judged_by_the_same_rule():
    """Rows written before ``check_verdict`` was stored: the check with a failing and a passing gate fails."""
    from hevval.campaign import report

    rows = [dict(run="a.mcap", check="soc", metric=m, verdict=v, status="ok", run_passed=False, campaign="c1")
            for m, v in (("slope", PASS), ("r2", FAIL), ("sdfe", PASS))]
    rows += [dict(run="a.mcap", check="fuel_rate", metric="r2", verdict=PASS, status="ok", run_passed=False,
                  campaign="c1")]
    st = report.states(pd.DataFrame(rows))
    assert st == {"a.mcap": {"soc": V.FAIL, "fuel_rate": V.PASS}}


# -- skip-if-done keys on the content hash --------------------------------------------------------

def test_a_log_re_recorded_in_place_is_validated_again(tmp_path):
    from hevval import ingest
    from hevval.campaign.orchestrate import validate_campaign
    from hevval.campaign.results import read_results
    from hevval.campaign.settings import ValidateSettings

    runs = tmp_path / "runs"
    runs.mkdir()
    path = runs / "r.mcap"
    shutil.copy(ECE, path)
    s1 = validate_campaign([str(path)], ValidateSettings(), tmp_path / "res", workers=1)
    assert s1.passed == [str(path)] and s1.skipped == 0
    s2 = validate_campaign([str(path)], ValidateSettings(), tmp_path / "res", workers=1)
    assert s2.skipped == 1 and s2.passed == [str(path)]  # done: skipped, its stored verdict counts
    run = ingest.read(ECE)
    ingest.write(run.with_channels({"battery.voltage": run["battery.voltage"] + 40.0}), path)  # re-recorded
    s3 = validate_campaign([str(path)], ValidateSettings(), tmp_path / "res", workers=1)
    assert s3.skipped == 0 and s3.failed == [str(path)]
    df = read_results(tmp_path / "res")
    assert df.groupby("campaign")["sha256"].first().nunique() == 2


# -- identify -o is the input however it is spelled --------------------------------------------------

@pytest.fixture
def bus_copy(tmp_path):
    from hevval.models.params import default_vehicle_dir

    bus = tmp_path / "bus"
    shutil.copytree(default_vehicle_dir(), bus)
    return bus


def _snapshot(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("spelling", ["dotdot", "symlink", "inside"])
def test_identify_output_spelled_otherwise_is_still_the_input(cli, bus_copy, tmp_path, spelling):
    before = _snapshot(bus_copy)
    if spelling == "dotdot":
        (tmp_path / "x").mkdir()
        out = tmp_path / "x" / ".." / "bus"
    elif spelling == "symlink":
        out = tmp_path / "link"
        out.symlink_to(bus_copy, target_is_directory=True)
    else:
        out = bus_copy / "identified"
    code, _, err = cli("identify", "battery", SAMPLE, "-o", out, "--base", bus_copy, "--force", "--model", "rint")
    assert code == 2 and "input vehicle" in err, err
    assert _snapshot(bus_copy) == before and not (bus_copy / "identified").exists()


# -- tau_2's interval ------------------------------------------------------------------------------

def test_each_time_constant_interval_is_that_of_its_partial_sum_of_logs(monkeypatch):
    """theta = (log tau1, log tau2/tau1): log tau2 = theta0 + theta1, so its variance is
    var0 + var1 + 2 cov01, whatever the fit.  The covariance is set here, so only the interval's
    arithmetic is under test."""
    from hevval.identify import battery as B
    from hevval.identify import lsq
    from test_identify_battery import synthetic_run

    real = lsq.sandwich_covariance
    block = np.array([[0.04, -0.03], [-0.03, 0.09]])

    def fake(jac, e, penalty=None, groups=None):
        cov = real(jac, e, penalty, groups)
        c = np.eye(cov.cov.shape[0]) * 1e-8
        c[-2:, -2:] = block  # the time constants' block comes last
        return replace(cov, cov=c)

    monkeypatch.setattr(B.lsq, "sandwich_covariance", fake)
    fit = B.fit_battery([synthetic_run("rc2", minutes=12)], "rc2")
    z = lsq.Z95
    for k, var in ((1, block[0, 0]), (2, block[0, 0] + block[1, 1] + 2 * block[0, 1])):
        e = fit.identified.get(f"tau{k}")
        s = math.sqrt(var)
        assert e.lo == pytest.approx(e.value * math.exp(-z * s), rel=1e-9), k
        assert e.hi == pytest.approx(e.value * math.exp(z * s), rel=1e-9), k
