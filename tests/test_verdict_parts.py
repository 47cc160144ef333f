"""The parts of the verdict, against independent references: the bias (numpy and the OLS identity),
the lag over series with holes (a delayed copy, and the unmasked lag), the totals (scipy's trapezoid),
the reason beside every NaN lag (hypothesis), user gates merged over the defaults or alone."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import trapezoid

from conftest import SAMPLE
from hevval.metrics.fit import fit_metrics, lag_seconds, masked_lag_seconds
from hevval.metrics.totals import Total, integral


def test_bias_is_the_mean_error_and_the_ols_identity():
    rng = np.random.default_rng(4)
    x = 300 + 10 * rng.normal(size=2000)
    y = 0.9 * x + 35 + rng.normal(size=2000)
    m = fit_metrics(x, y, dt=0.05)
    assert m.bias == pytest.approx(np.mean(y - x), rel=1e-12)
    assert m.bias == pytest.approx((m.slope - 1) * np.mean(x) + m.offset, rel=1e-9)
    assert fit_metrics(x, y + 2.5, dt=0.05).bias == pytest.approx(m.bias + 2.5, rel=1e-12)


def test_the_lag_over_holes_finds_the_delay_and_without_holes_is_the_plain_lag():
    rng = np.random.default_rng(7)
    n, dt, k = 4000, 0.05, 7  # the simulation lags by 7 samples
    base = np.convolve(rng.normal(size=n + k + 50), np.ones(20) / 20, mode="same")
    x = base[50:50 + n]
    y = base[50 - k:50 - k + n]
    assert lag_seconds(x, y, dt) == pytest.approx(k * dt)
    assert masked_lag_seconds(x, y, dt) == pytest.approx(lag_seconds(x, y, dt), abs=1e-12)
    hx, hy = x.copy(), y.copy()
    hx[rng.choice(n, n // 20, replace=False)] = np.nan  # 5 % of each series missing, not the same samples
    hy[rng.choice(n, n // 20, replace=False)] = np.nan
    assert masked_lag_seconds(hx, hy, dt) == pytest.approx(k * dt)
    m = fit_metrics(hx, hy, dt=dt)
    assert m.lag_s == pytest.approx(k * dt) and m.reason is None


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(st.floats(-1e3, 1e3), st.just(float("nan"))), min_size=0, max_size=40),
       st.lists(st.one_of(st.floats(-1e3, 1e3), st.just(float("nan"))), min_size=0, max_size=40),
       st.sampled_from([None, 0.05]))
def test_a_nan_lag_always_says_why(xs, ys, dt):
    n = min(len(xs), len(ys))
    m = fit_metrics(np.array(xs[:n], dtype=float), np.array(ys[:n], dtype=float), dt=dt)
    if math.isnan(m.lag_s):
        assert m.reason, m


def test_totals_are_trapezoids_over_the_scored_intervals():
    t = np.linspace(0, 100, 2001)
    y = 2 + np.sin(t / 7)
    ok = np.ones(t.size, dtype=bool)
    assert integral(t, y, ok) == pytest.approx(trapezoid(y, t), rel=1e-12)
    ok[500:700] = False  # left out: both ends of an interval must be scored
    keep = ok[1:] & ok[:-1]
    ref = trapezoid(y[:500], t[:500]) + trapezoid(y[700:], t[700:])
    assert integral(t, np.where(ok, y, np.nan), ok) == pytest.approx(ref, rel=1e-12)
    assert keep.sum() == t.size - 1 - 201
    tot = Total("total_fuel", 2.0, 2.1)
    assert tot.error_percent == pytest.approx(5.0) and tot.unit == "kg"
    assert math.isnan(Total("total_fuel", 0.0, 1.0).error_percent)


# -- gates: merged over the defaults, or alone ---------------------------------------------------

def test_a_user_gate_file_is_merged_over_the_defaults(tmp_path):
    from hevval.metrics.gates import merge
    from hevval.validation.pipeline import DEFAULT_GATES, load_gate_set

    g = tmp_path / "g.toml"
    g.write_text('[soc]\nr2 = { min = 0.999 }\n[default]\nrmse = { max = 1e9 }\n')
    merged = load_gate_set(g)
    alone = load_gate_set(g, gates_only=True)
    default = load_gate_set()
    b = {x.metric: x for x in merged.for_check("soc")}
    assert b["r2"].min == 0.999  # the user's bound replaces the default's
    assert b["slope"].min == pytest.approx(0.88) and b["bias"].max == pytest.approx(0.0477)  # the rest stay
    assert "rmse" in b and b["coverage"].min == 1.0
    assert {x.metric for x in alone.for_check("soc")} == {"r2", "rmse"}
    assert {x.metric for x in default.for_check("battery_voltage")} == {
        x.metric for x in merged.for_check("battery_voltage")} - {"rmse"}
    assert merged.on_skipped == "fail" and merged.source == f"{DEFAULT_GATES} + {g}"
    ign = tmp_path / "i.toml"
    ign.write_text('on_skipped = "ignore"\n')
    assert load_gate_set(ign).on_skipped == "ignore"
    assert merge(load_gate_set(ign, gates_only=True), default).on_skipped == "fail"


def test_gates_only_on_the_command_line(cli, tmp_path):
    g = tmp_path / "g.toml"
    g.write_text("[soc]\nr2 = { min = 0.5 }\n")
    code, out, err = cli("validate", SAMPLE, "--gates", g)
    assert code == 0 and "all 33 gates passed" in out
    code, out, err = cli("validate", SAMPLE, "--gates", g, "--gates-only")
    assert code == 0 and "all 1 gates passed" in out
    code, out, err = cli("validate", SAMPLE, "--gates-only")
    assert code == 2 and "--gates-only needs --gates FILE" in err


def test_gates_only_is_part_of_a_campaigns_settings(tmp_path):
    from hevval.campaign.settings import ValidateSettings

    g = tmp_path / "g.toml"
    g.write_text("[soc]\nr2 = { min = 0.5 }\n")
    merged = ValidateSettings(gates=str(g)).resolved().fingerprint
    alone = ValidateSettings(gates=str(g), gates_only=True).resolved().fingerprint
    assert merged != alone != ValidateSettings().resolved().fingerprint


def test_a_percent_bound_is_of_the_runs_own_mean(tmp_path):
    """``bias = { percent = 2 }``: |bias| <= 2 % of |mean(X)| of this run, whatever its level."""
    from hevval.core.errors import HevvalInputError
    from hevval.metrics.gates import evaluate, load_gates

    p = tmp_path / "g.toml"
    p.write_text("[fuel_rate]\nbias = { percent = 2.0 }\n")
    g = load_gates(p)
    rng = np.random.default_rng(2)
    for level in (1e-3, 4e-3):  # a city and a highway fuel rate [kg/s]
        x = level * (1 + 0.3 * rng.random(500))
        for rel, status in ((0.019, "pass"), (0.021, "fail"), (-0.021, "fail")):
            m = fit_metrics(x, x * (1 + rel), dt=0.1)
            (r,) = evaluate(g, "fuel_rate", m)
            assert r.status == status, (level, rel)
            assert r.max == pytest.approx(0.02 * np.mean(x)) and r.min == -r.max
            assert "2 % of |mean(X)|" in r.message
    p.write_text("[fuel_rate]\nr2 = { percent = 2.0 }\n")
    with pytest.raises(HevvalInputError, match="percent bound is for a metric in the signal's unit"):
        load_gates(p)


@pytest.mark.parametrize("name", ["ece15_bench.mcap", "hwfet_bench.mcap"])
def test_the_other_shipped_bench_runs_pass_too(cli, name):
    """The relative fuel bias bound transfers to a cycle burning four times CTCBC's fuel rate."""
    from conftest import ROOT

    code, out, err = cli("validate", ROOT / "datasets" / "bench" / name, "-q")
    assert code == 0, out + err
