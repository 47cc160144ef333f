"""Battery identification across runs without a SOC channel (issue 20, item 11).

Before: HWFET + NYCC together gave rc1 a negative R1 and tau1 = 6,843 s, HWFET's own
in-sample R^2 fell from 0.9987 to 0.77: later runs were placed on the SOC axis at their
first "resting" voltage.  Now every run but the first has its own free initial SOC, fitted
with the time constants; every knot is >= 0 (bounded least squares); the fit per run is
reported.  References: a synthetic pack with known parameters and starts (closed-form
RC response), scipy.optimize.nnls for the bounded solve, and held-out halves of the real
dyno runs that no fit saw."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import ROOT
from hevval import ingest
from hevval.identify.battery import BatteryRun, fit_battery
from hevval.models.battery import rc_filter

BEV = ROOT / "datasets" / "realdata" / "motives_bev"


def _real():
    h = ingest.read(BEV / "07_HWYFET_1.csv.gz", mapping=BEV / "mapping.toml")
    n = ingest.read(BEV / "10_NYCC_1.csv.gz", mapping=BEV / "mapping.toml")
    return h, n


@pytest.fixture(scope="module")
def real():
    return _real()


def _knots(fit):
    return np.concatenate([fit.r0_charge, fit.r0_discharge, *fit.r_charge, *fit.r_discharge])


def test_hwfet_and_nycc_together_fit_each_as_well_as_alone(real):
    h, n = real
    runs = [BatteryRun.from_run(h, "HWFET"), BatteryRun.from_run(n, "NYCC")]
    both = fit_battery(runs, "rc1", capacity_ah=150)
    alone = {r.name: fit_battery([r], "rc1", capacity_ah=150) for r in runs}
    assert np.all(_knots(both) >= 0) and np.all(both.ocv > 0)  # before: R1 < 0 at two knots
    assert 1.0 < both.tau[0] < 300.0  # before: 6,843 s, an interval to 198,033 s
    for r in runs:
        multi, single = both.identified.train_metrics[r.name], alone[r.name].identified.train_metrics[r.name]
        assert multi.r2 >= single.r2 - 1e-3, (r.name, multi.r2, single.r2)  # before: HWFET 0.77 against 0.9987
        assert multi.r2 > 0.997
    assert both.free_starts and both.soc0["HWFET"] == 0.5 and 0.3 < both.soc0["NYCC"] < 0.5
    note = next(x for x in both.identified.notes if x.startswith("fit per run"))
    assert "HWFET: R^2 0.99" in note and "NYCC: R^2 0.99" in note and "initial SOC" in note
    assert any(e.name == "soc0[NYCC]" for e in both.identified.estimates)


@pytest.mark.parametrize("model", ["rint", "rc1"])
def test_held_out_halves_score_at_least_as_well_as_each_single_run_fit(real, tmp_path, model):
    """Only two real cycles are shared, so each is cut in halves: the fits train on the first
    halves (HWFET's, NYCC's, or both) and are scored, as `validate --soc0 ocv` scores them, on
    both second halves, which no fit saw.  The pooled held-out R^2 (mean over the two) of the
    two-run fit is at least that of each single-run fit."""
    h, n = real

    def halves(name, r):
        m = r.duration / 2
        return (f"{name}1", r.window(0, m)), (f"{name}2", r.window(m, r.duration))

    from hevval.identify.job import identify_runs

    (h1, (h2n, h2)), (n1, (n2n, n2)) = halves("H", h), halves("N", n)
    tests = [(h2n, h2), (n2n, n2)]
    pooled = {}
    for label, train in (("H1", [h1]), ("N1", [n1]), ("H1+N1", [h1, n1])):
        job = identify_runs("battery", train, tmp_path / label.replace("+", "_"), tests, model=model,
                            capacity_ah=150)
        held = [r for r in job.rows if r.role == "test"]
        assert len(held) == 2 and all(r.status == "ok" for r in held)
        pooled[label] = float(np.mean([r.r2 for r in held]))
    assert pooled["H1+N1"] >= max(pooled["H1"], pooled["N1"]), pooled


def _synthetic(start: float, seed: int, n: int = 6000, dt: float = 0.1):
    """A pack with V_oc = 350 + 40 SOC [V], R0 = 50 mOhm, one RC branch R1 = 30 mOhm, tau 20 s,
    50 Ah, driven by random current pulses; SOC starts at ``start``; 10 mV noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    steps = rng.choice([-120.0, -60.0, 0.0, 40.0, 90.0], size=n // 50)
    i = np.repeat(steps, 50)[:n]
    q = np.concatenate([[0.0], np.cumsum(0.5 * (i[1:] + i[:-1]) * dt)])
    soc = start + q / (50 * 3600)
    v = 350 + 40 * soc + 0.05 * i + rc_filter(0.03 * i, dt, 20.0) + rng.normal(0, 0.01, n)
    return BatteryRun(f"run{seed}", t, i, v)


def test_free_starts_recover_a_known_pack_and_its_starts():
    """Runs whose SOC ranges overlap (each moves about 3 %): their starts relative to the first
    are identified through the shared V_oc curve.  (Runs far apart on the SOC axis share no
    V_oc knot with data: their starts are then set by the smoothness penalty alone, and only
    their resistances and time constants are identified.)"""
    runs = [_synthetic(0.60, 1), _synthetic(0.585, 2), _synthetic(0.615, 3)]
    fit = fit_battery(runs, "rc1", capacity_ah=50, soc_anchor=0.6)
    assert fit.soc0["run2"] == pytest.approx(0.585, abs=0.003) and fit.soc0["run3"] == pytest.approx(0.615, abs=0.003)
    assert fit.tau[0] == pytest.approx(20.0, rel=0.1)
    assert np.allclose(fit.r0_discharge, 0.05, rtol=0.05) and np.allclose(fit.r0_charge, 0.05, rtol=0.05)
    assert np.allclose(fit.r_discharge[0], 0.03, rtol=0.15)
    slope = np.polyfit(fit.ocv_soc, fit.ocv, 1)[0]
    assert slope == pytest.approx(40.0, rel=0.05)  # V_oc per SOC, the one thing without SOC it can know
    for r in runs:
        assert fit.identified.train_metrics[r.name].rmse < 0.015  # the noise level


def test_a_run_that_fits_far_worse_is_named():
    """A run whose voltage sensor reads through a wrong, drifting gain: its fit is reported
    on its own and it is named, not averaged away."""
    good = [_synthetic(0.60, 1), _synthetic(0.40, 2), _synthetic(0.70, 4)]
    bad = _synthetic(0.5, 3)
    bad.voltage = bad.voltage * (1 + 0.02 * np.sin(bad.t / 40.0))
    fit = fit_battery(good + [bad], "rc1", capacity_ah=50, soc_anchor=0.6)
    notes = fit.identified.notes
    assert any(n.startswith("run run3 fits far worse than the others") for n in notes), notes
    assert not any("run run1 fits far worse" in n or "run run2 fits far worse" in n for n in notes)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10**6), st.integers(2, 12))
def test_nonneg_solve_equals_scipy_nnls(seed, p):
    """The bounded solve against scipy.optimize.nnls on the same least-squares problem."""
    from scipy.optimize import nnls

    from hevval.identify.battery import nonneg_solve

    rng = np.random.default_rng(seed)
    x = rng.normal(size=(40, p)) * rng.uniform(0.1, 10, p)
    y = rng.normal(size=40) * 3
    b = nonneg_solve(x.T @ x, x.T @ y, np.zeros(p))
    ref = nnls(x, y)[0]
    assert np.all(b >= 0)
    # same minimum (the minimiser is unique for a full-rank x)
    assert np.sum((x @ b - y) ** 2) == pytest.approx(np.sum((x @ ref - y) ** 2), rel=1e-7, abs=1e-9)
    np.testing.assert_allclose(b, ref, rtol=1e-5, atol=1e-7)
