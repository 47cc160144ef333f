"""One verdict (issue 19 item 6): ``validate``, ``campaign validate`` and ``campaign report`` (and the
campaign's HTML and JUnit) give the same exit code and the same per-check verdicts on one folder of
runs: one that validates nothing, one with a check whose gates disagree (mixed verdicts), and one
re-recorded in place between two campaigns (skip-if-done keys on the content hash).

The folder's gate file sets only ``on_skipped = "ignore"`` over the defaults: a run on which no check
can run then has no failing gate, and only the "nothing validated" rule fails it (what
``campaign report`` used to call a pass)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT

ECE = ROOT / "datasets" / "bench" / "ece15_bench.mcap"


def _write_run(path: Path, fuel_factor: float = 1.0) -> None:
    """The ECE-15 bench run, its measured fuel rate scaled (a meter reading ``fuel_factor`` x)."""
    from hevval import ingest

    run = ingest.read(ECE)
    if fuel_factor != 1.0:
        run = run.with_channels({"engine.fuel_rate": fuel_factor * run["engine.fuel_rate"]})
    ingest.write(run, path)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("one_verdict")
    runs = d / "runs"
    runs.mkdir()
    # nothing validated: a log with a speed and a gear but no check's channels
    t = np.arange(0, 60, 0.05)
    pd.DataFrame({"t": t, "vehicle.speed": 5 + np.sin(t / 5), "amt.gear": np.full(t.size, 2.0)}).to_csv(
        runs / "nothing.csv", index=False)
    # mixed verdicts: the fuel meter reads 4 % low, so fuel_rate's slope, R^2 and SDFE pass and
    # its bias and fuel total fail
    _write_run(runs / "mixed.mcap", fuel_factor=0.96)
    _write_run(runs / "rerecorded.mcap")  # passes now; re-recorded below
    gates = d / "ignore.toml"
    gates.write_text('on_skipped = "ignore"\n')
    return d, runs, gates


def _validate(cli, path: Path, gates: Path, tmp: Path):
    out = tmp / (path.stem + ".json")
    code, _, err = cli("validate", path, "--gates", gates, "-q", "--json", out)
    assert code in (0, 1), err
    return code, json.loads(out.read_text())


def _campaign(cli, runs: Path, res: Path, gates: Path, tmp: Path, tag: str):
    code, out, err = cli("campaign", "validate", str(runs / "*"), "-o", res, "--gates", gates, "--workers", "1",
                         "--junit", tmp / f"cv-{tag}.xml", "--html", tmp / f"cv-{tag}.html")
    assert code in (0, 1), out + err
    rcode, rout, rerr = cli("campaign", "report", res, "--junit", tmp / f"cr-{tag}.xml", "--html", tmp / f"cr-{tag}.html")
    assert rcode in (0, 1), rout + rerr
    return code, out, rcode, rout


def _agree(cli, runs: Path, res: Path, gates: Path, tmp: Path, tag: str) -> dict:
    """Every verdict of validate, campaign validate and campaign report on the folder is the same."""
    import junitparser

    from hevval.campaign import report
    from hevval.campaign.results import read_results

    singles = {str(p): _validate(cli, p, gates, tmp) for p in sorted(runs.iterdir())}
    code, out, rcode, rout = _campaign(cli, runs, res, gates, tmp, tag)
    any_fail = any(c == 1 for c, _ in singles.values())
    assert code == rcode == int(any_fail), (code, rcode, out, rout)
    df = report.latest(read_results(res))
    stored = report.run_states(df)
    states = report.states(df)
    n_pass = sum(1 for c, _ in singles.values() if c == 0)
    assert f"{len(singles)} runs: {n_pass} passed, {len(singles) - n_pass} failed a gate, 0 could not be read" in rout
    for run, (c, doc) in singles.items():
        assert stored[run] == ("pass" if c == 0 else "fail"), run
        assert doc["passed"] is (c == 0)
        assert {k: v["state"] for k, v in doc["verdict"]["checks"].items()} == states[run], run
        if doc["nothing_validated"]:
            assert f"  {run}: {doc['nothing_validated']}" in rout
    for xml in (tmp / f"cv-{tag}.xml", tmp / f"cr-{tag}.xml"):
        suites = {s.name: s for s in junitparser.JUnitXml.fromfile(str(xml))}
        assert set(suites) == set(singles)
        for run, (c, _) in singles.items():
            assert (suites[run].failures > 0) is (c == 1), (xml.name, run)
    for page in (tmp / f"cv-{tag}.html", tmp / f"cr-{tag}.html"):
        assert f"{len(singles)} runs: {n_pass} passed, {len(singles) - n_pass} failed a gate" in page.read_text()
    return singles


def test_validate_campaign_validate_and_campaign_report_agree(cli, folder, tmp_path):
    d, runs, gates = folder
    res = d / "res"
    first = _agree(cli, runs, res, gates, tmp_path, "1")
    nothing, mixed, rerec = (first[str(runs / n)] for n in ("nothing.csv", "mixed.mcap", "rerecorded.mcap"))
    # the three cases are what they are meant to be
    assert nothing[0] == 1 and nothing[1]["nothing_validated"] and not any(
        g["status"] == "fail" for g in nothing[1]["gates"])
    fuel = mixed[1]["verdict"]["checks"]["fuel_rate"]
    statuses = {g["metric"]: g["status"] for g in mixed[1]["gates"] if g["check"] == "fuel_rate"}
    assert fuel["state"] == "fail" and "pass" in statuses.values() and "fail" in statuses.values()
    assert statuses["slope"] == "pass" and statuses["total_fuel"] == "fail"
    assert rerec[0] == 0

    # a second campaign on the unchanged folder skips every run and keeps their stored verdicts
    code, out, rcode, _ = _campaign(cli, runs, res, gates, tmp_path, "2")
    assert "3 already done" in out and code == rcode == 1

    # re-recorded in place: another content at the same path is validated again, and now fails
    _write_run(runs / "rerecorded.mcap", fuel_factor=0.9)
    second = _agree(cli, runs, res, gates, tmp_path, "3")
    assert second[str(runs / "rerecorded.mcap")][0] == 1
    from hevval.campaign.results import read_results

    df = read_results(res)
    sha = df[df["run"] == str(runs / "rerecorded.mcap")]["sha256"].unique()
    assert len(sha) == 2  # both recordings are in the table, the report reads the latest


def test_a_later_successful_run_supersedes_the_rows_that_could_not_read_it(cli, tmp_path):
    """A file missing on the first campaign (an error row: "no such file") and there on the second:
    the report counts the second, however the path was spelled (issue 24)."""
    import os

    from hevval.campaign import report
    from hevval.campaign.results import read_results

    runs = tmp_path / "runs"
    runs.mkdir()
    shutil.copy(ECE, runs / "a.mcap")
    res = tmp_path / "res"
    code, out, err = cli("campaign", "validate", str(runs / "*.mcap"), "-o", res, "--workers", "1")
    assert code == 0, out + err
    # an error row for the same file under its relative spelling, as a worker started elsewhere wrote it
    from hevval.campaign import job, results
    from hevval.campaign.settings import ValidateSettings

    rel = os.path.relpath(runs / "a.mcap")
    w = results.PartWriter(res, "00000000T000000-0000", job.COLUMNS)
    w.add([job.error_row(rel, None, f"error: {rel}: no such file", ValidateSettings().resolved())])
    w.flush()
    df = report.latest(read_results(res))
    assert set(report.run_states(df).values()) == {"pass"}
    code, out, err = cli("campaign", "report", res)
    assert code == 0 and "1 runs: 1 passed" in out, out
    # the other way round: an error after the success is the latest word on that file
    w = results.PartWriter(res, "99999999T000000-0000", job.COLUMNS)
    w.add([job.error_row(str(runs / "a.mcap"), None, "error: gone", ValidateSettings().resolved())])
    w.flush()
    code, out, err = cli("campaign", "report", res)
    assert code == 1 and "1 could not be read" in out
