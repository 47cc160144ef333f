"""The default gates are the paper's Tables 3 and 5 with one stated margin each, evaluated at the
paper's operating points, and every number of the gate file is recomputed here from those sources.

The paper's tables are copied with their citation into ``tests/data/paper/`` so that this file runs in
any clone; where ``../shared/paper`` is beside the checkout (always in CI) the copies are held to the
paper's own text, and a skip of that comparison under ``CI=true`` fails (``must_run_in_ci``)."""

from __future__ import annotations

import csv
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hevval.metrics.fit import fit_metrics
from hevval.metrics.gates import evaluate, load_gates

ROOT = Path(__file__).resolve().parents[1]
GATES = ROOT / "datasets" / "gates"
COPIES = ROOT / "tests" / "data" / "paper"
PAPER = ROOT.parent / "shared" / "paper" / "parallel-hybrid-bus.txt"

# the margins the header of default.toml states
SLOPE_MARGIN, R2_MARGIN, SDFE_FACTOR, TOTAL_FACTOR = 0.05, 0.05, 1.5, 1.5
#: the battery voltage's SDFE is scaled by the impedance ratio (default.toml says why); its operating SOC
IMPEDANCE_SCALED, OPERATING_SOC = {"battery_voltage"}, 0.6
#: whose mean error is Table 5's (the paper judges fuel by the cycle total, Section 4.1)
BIAS_FROM_TABLE5 = {"fuel_rate": "Fuel consumption"}


def _csv(name: str) -> list[dict]:
    lines = [ln for ln in (GATES / name).read_text(encoding="utf-8").splitlines() if not ln.startswith("#")]
    return list(csv.DictReader(lines))


def _table3() -> list[dict]:
    return _csv("paper_table3.csv")


def _table5() -> list[dict]:
    return _csv("paper_table5.csv")


def _points() -> dict[str, float]:
    return {r["check"]: float(r["mean_x"]) for r in _csv("paper_operating_points.csv")}


def _copy(name: str) -> str:
    """A quoted table of tests/data/paper without its citation header."""
    return "".join(ln for ln in (COPIES / name).read_text(encoding="utf-8").splitlines(keepends=True)
                   if not ln.startswith("#"))


def _numbers(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", line.split("\t", 1)[1])]


# -- the copies are the paper's text ----------------------------------------------------------

@pytest.mark.must_run_in_ci
@pytest.mark.parametrize("name, start, end", [("table1.txt", "Table 1. Vehicel parameters.",
                                                "automatic manual transmission (AMT). Each subsystem"),
                                               ("table3.txt", "Table 3. Analysis", "Table 4."),
                                               ("table5.txt", "Table 5. results", "Figure 17.")])
def test_the_copied_tables_are_the_papers_text(name, start, end):
    if not PAPER.exists():
        pytest.skip("../shared/paper not beside the checkout")
    text = PAPER.read_text(encoding="utf-8")
    block = text[text.index(start):]
    block = block[:block.index(end)]
    assert _copy(name).rstrip() == block.rstrip()


def test_table3_data_is_the_papers_table():
    """The CSV holds the figures printed in Table 3 (tests/data/paper/table3.txt), item by item."""
    block = _copy("table3.txt")
    rows = _table3()
    assert len(rows) == 6
    for row in rows:
        line = next(ln for ln in block.splitlines() if ln.startswith(row["item"]))
        assert _numbers(line) == [float(row[k]) for k in ("slope", "offset", "r2", "sdfe")], line


def test_table5_data_is_the_papers_table():
    """The CSV holds Table 5 as printed, and each printed error is (simulation - experiment) / experiment
    of the printed values to about the printed digit."""
    block = _copy("table5.txt")
    rows = _table5()
    assert len(rows) == 5
    for row in rows:
        line = next(ln for ln in block.splitlines() if ln.startswith(row["item"]))
        sim, exp, err = _numbers(line)
        assert (sim, exp, err) == (float(row["simulation"]), float(row["experiment"]), float(row["error_percent"]))
        # printed to 2 digits, not always rounded to nearest (5480 vs 5272 is +3.95 %, printed 4.0 %)
        assert 100 * (sim - exp) / exp == pytest.approx(err, abs=0.06)


def test_fuel_unit_factor_is_the_reference_bus_density():
    ref = tomllib.loads((ROOT / "datasets" / "vehicles" / "reference_bus" / "vehicle.toml").read_text())
    rho = ref["engine"]["fuel_density_kg_per_m3"]
    row = next(r for r in _table3() if r["check"] == "fuel_rate")
    assert float(row["to_si"]) == pytest.approx(1e-3 / 3600.0 * rho, rel=1e-12)  # L/h -> kg/s


# -- the operating points come from their stated sources ----------------------------------------

def test_operating_points_are_their_sources():
    pts = _points()
    assert set(pts) == {r["check"] for r in _table3()}
    # Table 1: 11Ah Lithium-ion, 336 V
    line = next(ln for ln in _copy("table1.txt").splitlines() if ln.startswith("Battery"))
    assert pts["battery_voltage"] == float(re.search(r"(\d+) V", line).group(1))
    assert pts["battery_current"] == 0.0  # SOC balanced (Section 4.2.2): eq. (11) gives a zero mean current
    stats = next(r for r in csv.DictReader((ROOT / "datasets" / "cycles" / "cycle_stats.csv").open())
                 if r["cycle"] == "ctcbc")
    assert pts["vehicle_speed"] == pytest.approx(float(stats["vmean_incl_stops_kmh"]), abs=0.005)
    fuel = next(r for r in _table5() if r["item"] == "Fuel consumption")
    litres = float(fuel["experiment"]) / 100 * float(stats["distance_km"])
    assert pts["fuel_rate"] == pytest.approx(litres / (float(stats["duration_s"]) / 3600), abs=5e-5)
    # the reference pack at 60 % SOC has Table 1's nominal voltage (datasets/README.md: 336.3 V)
    pack = np.genfromtxt(ROOT / "datasets" / "vehicles" / "reference_bus" / "battery_pack.csv", delimiter=",",
                         names=True)
    assert pts["soc"] == 100 * OPERATING_SOC
    assert float(np.interp(OPERATING_SOC, pack["soc"], pack["ocv_V"])) == pytest.approx(pts["battery_voltage"], abs=0.5)


@pytest.mark.slow
def test_the_amt_operating_point_is_the_reference_bus_over_ctcbc():
    """The paper gives no mean AMT torque: the gate file takes the reference bus's, simulated over CTCBC."""
    from hevval.sim.simulate import simulate

    res = simulate("ctcbc")  # as `hevval simulate --cycle ctcbc`
    assert _points()["amt_torque"] == pytest.approx(float(np.mean(res.run["amt.output_torque"])), rel=0.01)


# -- every bound of default.toml, recomputed ----------------------------------------------------

def _impedance_ratio() -> float:
    """R_ref / R_paper of default.toml: the reference pack's mean of charge and discharge resistance at
    the operating SOC over the paper's std V / std I implied by Table 3 (std Y = SDFE / sqrt(1 - R^2))."""
    rows = {r["check"]: r for r in _table3()}
    std = {k: float(rows[k]["sdfe"]) / math.sqrt(1 - float(rows[k]["r2"])) for k in ("battery_voltage", "battery_current")}
    r_paper = std["battery_voltage"] / std["battery_current"]
    pack = np.genfromtxt(ROOT / "datasets" / "vehicles" / "reference_bus" / "battery_pack.csv", delimiter=",",
                         names=True)
    r_ref = 0.5 * (np.interp(OPERATING_SOC, pack["soc"], pack["r_charge_ohm"])
                   + np.interp(OPERATING_SOC, pack["soc"], pack["r_discharge_ohm"]))
    return float(r_ref / r_paper)


def _expected_bounds() -> dict[str, dict]:
    """Every bound of default.toml as the header's formulas give it, from the CSVs."""
    pts = _points()
    t5 = {r["item"]: r for r in _table5()}
    out = {}
    for r in _table3():
        c = r["check"]
        a, b, to_si = float(r["slope"]), float(r["offset"]), float(r["to_si"])
        dev = abs(a - 1.0) + SLOPE_MARGIN
        sdfe = SDFE_FACTOR * float(r["sdfe"]) * to_si * (_impedance_ratio() if c in IMPEDANCE_SCALED else 1.0)
        x = pts[c]
        if c in BIAS_FROM_TABLE5:  # relative, of the run's own mean: {percent = ..}
            bias = {"percent": TOTAL_FACTOR * abs(float(t5[BIAS_FROM_TABLE5[c]]["error_percent"]))}
        else:
            half = (abs((a - 1.0) * x + b) + SLOPE_MARGIN * abs(x)) * to_si
            bias = [-half, half]
        g = {"slope": [1.0 - dev, 1.0 + dev], "r2": {"min": float(r["r2"]) - R2_MARGIN}, "sdfe": {"max": sdfe},
             "bias": bias}
        out[c] = g
    owner = {"total_fuel": "fuel_rate", "total_energy_stored": "battery_current",
             "total_energy_drawn": "battery_current"}
    for r in _table5():
        if r["total"]:
            e = TOTAL_FACTOR * abs(float(r["error_percent"]))
            out[owner[r["total"]]][r["total"]] = [-e, e]
    return out


def _close(got, want, rel=1e-4):
    if isinstance(want, dict):
        return set(got) == set(want) and all(_close(got[k], want[k], rel) for k in want)
    if isinstance(want, list):
        return len(got) == len(want) and all(_close(g, w, rel) for g, w in zip(got, want))
    return got == pytest.approx(want, rel=rel, abs=1e-12)


def test_every_default_bound_is_its_stated_derivation():
    doc = tomllib.loads((GATES / "default.toml").read_text(encoding="utf-8"))
    want = _expected_bounds()
    assert {k for k, v in doc.items() if isinstance(v, dict)} - {"default"} == set(want)
    for check, bounds in want.items():
        assert set(doc[check]) == set(bounds), check  # nothing beside the derivations
        for metric, bound in bounds.items():
            # the file writes its numbers to 5 significant digits
            assert _close(doc[check][metric], bound), (check, metric, doc[check][metric], bound)
    # no margin on coverage: a NaN where the model is declared defined is a failure
    assert doc["default"] == {"coverage": {"min": 1.0}} and doc["on_skipped"] == "fail"


def test_the_impedance_ratio_is_the_stated_one():
    """default.toml states R_paper = 0.13508 V/A, R_ref = 0.28787 ohm, ratio 2.1312."""
    assert _impedance_ratio() == pytest.approx(2.1312, abs=5e-5)
    text = (GATES / "default.toml").read_text(encoding="utf-8")
    assert "0.13508 V/A" in text and "0.28787 ohm" in text and "ratio 2.1312" in text


def test_the_papers_own_fits_pass_the_default_gates():
    """Table 3's model passes its own gates (the margins are on the accepting side): its slope, R^2 and
    SDFE, its mean error at the operating point, and Table 5's totals."""
    gates = load_gates(GATES / "default.toml")
    pts = _points()
    t5 = {r["total"]: float(r["error_percent"]) for r in _table5() if r["total"]}
    for r in _table3():
        b = {b.metric: b for b in gates.for_check(r["check"])}
        a, off, to_si = float(r["slope"]), float(r["offset"]), float(r["to_si"])
        r2, sdfe = float(r["r2"]), float(r["sdfe"]) * to_si
        x = pts[r["check"]] * to_si
        mean_error = ((a - 1.0) * pts[r["check"]] + off) * to_si
        if r["check"] in BIAS_FROM_TABLE5:
            mean_error = t5["total_fuel"] / 100 * x
        lo, hi = b["bias"].limits(x)
        assert b["slope"].min <= a <= b["slope"].max
        assert r2 >= b["r2"].min and sdfe <= b["sdfe"].max
        assert lo <= mean_error <= hi, r["check"]
        for name, err in t5.items():
            if name in b:
                assert b[name].min <= err <= b[name].max


# -- coverage ------------------------------------------------------------------------------

def test_coverage_is_the_share_of_measured_samples_with_a_simulated_value():
    rng = np.random.default_rng(1)
    x = np.sin(np.linspace(0, 20, 1000)) + 0.01 * rng.normal(size=1000)
    y = x.copy()
    y[100:150] = np.nan  # the model gave nothing over 5 % of the run
    x[900:] = np.nan  # the measurement has a gap: not the model's fault
    m = fit_metrics(x, y, dt=0.05)
    assert m.coverage == pytest.approx(850 / 900)
    assert m.n == 850
    assert fit_metrics(x, x).coverage == 1.0
    assert math.isnan(fit_metrics(np.full(5, np.nan), np.ones(5)).coverage)


@pytest.mark.parametrize("holes", [slice(2000, 2400), slice(5000, 5001)])
def test_a_model_that_gives_nan_where_it_is_defined_fails_the_default_gates(holes):
    """The fit over the remaining samples is perfect, so only coverage can catch it: 3.3 % of the
    samples, or a single one."""
    gates = load_gates(GATES / "default.toml")
    t = np.arange(0, 600, 0.05)
    x = 300 + 20 * np.sin(t / 7.0)
    y = x.copy()
    y[holes] = np.nan
    verdicts = {g.metric: g.status for g in evaluate(gates, "battery_voltage", fit_metrics(x, y, dt=0.05))}
    assert verdicts["coverage"] == "fail"
    assert all(s == "pass" for m, s in verdicts.items() if m != "coverage")
    ok = {g.metric: g.status for g in evaluate(gates, "battery_voltage", fit_metrics(x, x, dt=0.05))}
    assert set(ok.values()) == {"pass"}


# -- the docs explain the verdict in one table --------------------------------------------------

@pytest.mark.parametrize("doc", ["README.md", "docs/validate.md"])
def test_the_docs_explain_every_gated_metric_in_one_table(doc):
    """README and docs/validate.md each hold one table: metric, what it catches, its bound, where the
    bound comes from; it names every metric the default gates bound."""
    text = (ROOT / doc).read_text(encoding="utf-8")
    head = "| metric | what it catches | bound | where the bound comes from |"
    assert text.count(head) == 1, doc
    table = text[text.index(head):].split("\n\n", 1)[0]
    rows = [ln for ln in table.splitlines()[2:] if ln.startswith("|")]
    doc_gates = tomllib.loads((GATES / "default.toml").read_text(encoding="utf-8"))
    metrics = {m for k, v in doc_gates.items() if isinstance(v, dict) for m in v}
    cells = [re.split(r"(?<!\\)\|", r)[1:-1] for r in rows]  # a cell may hold an escaped \|
    named = " ".join(c[0] for c in cells)
    missing = [m for m in metrics if f"`{m}" not in named and f"`{m.rsplit('_', 1)[0]}" not in named]
    assert not missing, (doc, missing)
    assert all(len(c) == 4 and all(x.strip() for x in c) for c in cells), doc
