"""JUnit XML: valid against the Ant-format schema, read by junitparser, one case per check and gate."""

from __future__ import annotations

from pathlib import Path

import pytest
from lxml import etree

import report_results
from hevval.metrics.gates import FAIL, PASS, SKIP
from hevval.report import junit, write_outputs
from hevval.validation.result import SKIPPED

XSD = Path(__file__).parent / "data" / "junit" / "junit.xsd"


@pytest.fixture(scope="module")
def schema():
    return etree.XMLSchema(etree.parse(str(XSD)))


def _write(result, tmp_path) -> Path:
    out = tmp_path / "checks.xml"
    write_outputs(result, junit=out)
    return out


@pytest.mark.parametrize("make", [report_results.sample_result, report_results.mixed_result,
                                  lambda: report_results.mixed_result("ignore")])
def test_validates_against_the_schema(schema, tmp_path, make):
    out = _write(make(), tmp_path)
    doc = etree.parse(str(out))
    assert schema.validate(doc), schema.error_log


def test_schema_rejects_what_ci_parsers_would_misread(schema):
    # the schema is not a rubber stamp: a testcase without classname, a failure without
    # type, a count that is not a number are refused
    good = etree.fromstring(junit.dumps(report_results.mixed_result()).encode())
    assert schema.validate(good)
    for mutate in (lambda d: d.find(".//testcase").attrib.pop("classname"),
                   lambda d: d.find(".//failure").attrib.pop("type"),
                   lambda d: d.find("testsuite").set("failures", "two"),
                   lambda d: d.find(".//failure/..").insert(0, etree.Element("skipped"))):  # failed and skipped
        bad = etree.fromstring(junit.dumps(report_results.mixed_result()).encode())
        mutate(bad)
        assert not schema.validate(bad)


def test_one_case_per_check_and_gate_with_metric_bound_and_value(tmp_path):
    from junitparser import Failure, JUnitXml, Skipped

    result = report_results.mixed_result()
    xml = JUnitXml.fromfile(str(_write(result, tmp_path)))
    suites = list(xml)
    assert len(suites) == 1
    suite = suites[0]
    cases = {c.name: c for c in suite}
    expected = {f"{c.name}.ran" for c in result.checks} | {f"{g.check}.{g.metric}" for g in result.gates}
    assert set(cases) == expected and len(list(suite)) == len(expected)
    assert suite.tests == len(expected)
    assert all(c.classname == "hevval." + c.name.split(".")[0] for c in cases.values())

    failed = [g for g in result.gates if g.status == FAIL]
    assert failed and suite.failures == len(failed)
    for g in failed:
        res = cases[f"{g.check}.{g.metric}"].result
        assert len(res) == 1 and isinstance(res[0], Failure) and res[0].type == "GateFailure"
        assert res[0].message == g.message
    amt = cases["amt_torque.r2"].result[0].message
    r2 = result.check("amt_torque").metrics.r2
    assert r2 < 0.99 and amt == f"r2 = {r2:.6g}, gate r2 >= 0.99"  # metric, value and bound
    for g in result.gates:
        if g.status == PASS:
            assert cases[f"{g.check}.{g.metric}"].is_passed

    skipped = [c for c in result.checks if c.status == SKIPPED]
    assert [c.name for c in skipped] == ["fuel_rate"]
    ran = cases["fuel_rate.ran"].result
    assert isinstance(ran[0], Skipped) and ran[0].message == "missing channel(s): engine.fuel_rate"
    # the gate of a skipped check counts as failed under on_skipped = "fail"
    assert isinstance(cases["fuel_rate.r2"].result[0], Failure)
    assert suite.skipped == 1
    r2 = result.check("battery_voltage").metrics.r2
    assert cases["battery_voltage.ran"].is_passed and f"R2 = {r2:.6g}" in cases["battery_voltage.ran"].system_out


def test_ignored_gates_of_a_skipped_check_are_skipped(tmp_path):
    from junitparser import JUnitXml, Skipped

    result = report_results.mixed_result("ignore")
    assert any(g.status == SKIP for g in result.gates)
    suite = next(iter(JUnitXml.fromfile(str(_write(result, tmp_path)))))
    cases = {c.name: c for c in suite}
    assert isinstance(cases["fuel_rate.r2"].result[0], Skipped)
    assert suite.skipped == 2 and suite.failures == sum(g.status == FAIL for g in result.gates)


def test_provenance_in_properties(tmp_path):
    from junitparser import JUnitXml

    result = report_results.sample_result()
    suite = next(iter(JUnitXml.fromfile(str(_write(result, tmp_path)))))
    props = {p.name: p.value for p in suite.properties()}
    assert props["sha256"] == result.sha256 and props["input"] == result.source
    assert props["hevval_version"] == result.hevval_version and props["vehicle"] == result.vehicle_name
    assert suite.failures == 0 and suite.errors == 0 and suite.skipped == 0
    assert suite.name == f"hevval validate {result.source}"


def test_cli_writes_every_report_and_keeps_exit_codes(tmp_path):
    from junitparser import JUnitXml
    from typer.testing import CliRunner

    from hevval.cli import app

    gates = tmp_path / "strict.toml"
    gates.write_text(report_results.MIXED_GATES)
    out = {k: tmp_path / f"report.{k}" for k in ("html", "rrd", "xml")}
    args = ["validate", str(report_results.SAMPLE), "-q", "--gates", str(gates), "--gates-only",
            "--html", str(out["html"]), "--rrd", str(out["rrd"]), "--junit", str(out["xml"])]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 1, res.output  # a gate failed: exit 1, reports still written
    suite = next(iter(JUnitXml.fromfile(str(out["xml"]))))
    expected = report_results._validate(report_results.sample_run(), report_results.MIXED_GATES, "strict.toml")
    assert suite.failures == len(expected.failed_gates) >= 2
    assert suite.tests == len(expected.checks) + len(expected.gates)
    assert out["html"].stat().st_size > 1_000_000 and out["rrd"].stat().st_size > 1_000_000

    res = CliRunner().invoke(app, ["validate", str(report_results.SAMPLE), "-q", "--junit", str(tmp_path / "ok.xml")])
    assert res.exit_code == 0 and next(iter(JUnitXml.fromfile(str(tmp_path / "ok.xml")))).failures == 0

    bad = tmp_path / "missing.csv"
    res = CliRunner().invoke(app, ["validate", str(bad), "--junit", str(tmp_path / "bad.xml")])
    assert res.exit_code == 2 and not (tmp_path / "bad.xml").exists()
    # a wrong suffix is refused before anything is written
    res = CliRunner().invoke(app, ["validate", str(report_results.SAMPLE), "-q", "--junit", str(tmp_path / "j.xml"),
                                   "--html", str(tmp_path / "r.pdf")])
    assert res.exit_code == 2 and not (tmp_path / "j.xml").exists()
