"""Campaigns: many runs validated into one results table, on a local pool or a Dask cluster.

References: every row is checked against ``validate_file`` run separately on the same run;
JUnit files are read back with junitparser; the HTML report is checked for its figures and
for nothing fetched from outside."""

import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT

ECE = ROOT / "datasets" / "bench" / "ece15_bench.mcap"
CSV = ROOT / "datasets" / "bench" / "ctcbc_bench.csv.gz"


def _runs(folder: Path, n: int = 3, bad: bool = False, csv: bool = False) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        shutil.copy(ECE, folder / f"r{i}.mcap")
    if csv:
        shutil.copy(CSV, folder / "city.csv.gz")
    if bad:
        (folder / "bad.mcap").write_bytes(b"\x89MCAP0\r\nnot really")
    return folder


def _sorted(df: pd.DataFrame) -> pd.DataFrame:
    cols = [c for c in df.columns if c != "campaign"]
    return df[cols].sort_values(["run", "check", "metric"], na_position="first").reset_index(drop=True)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """One local campaign over 3 copies of the ECE-15 bench run, the CTCBC CSV and a corrupt file."""
    from hevval.campaign.orchestrate import validate_campaign
    from hevval.campaign.results import read_results
    from hevval.campaign.settings import ValidateSettings

    d = tmp_path_factory.mktemp("campaign")
    runs = _runs(d / "runs", 3, bad=True, csv=True)
    s = validate_campaign([str(runs / "*.mcap"), str(runs / "*.csv.gz")], ValidateSettings(), d / "res", workers=2)
    return d, runs, s, read_results(d / "res")


def test_rows_equal_validate_run_separately(campaign):
    from hevval.metrics.fit import NAMES
    from hevval.validation.pipeline import validate_file

    d, runs, s, df = campaign
    for name in ("r0.mcap", "city.csv.gz"):
        path = str(runs / name)
        ref = validate_file(path)
        g = df[df["run"] == path]
        assert len(g) == sum(len(NAMES) + len(c.totals) for c in ref.checks)
        verdicts = {(v.check, v.metric): v.status for v in ref.gates}
        for c in ref.checks:
            totals = {tot.name: tot for tot in c.totals}
            for m in list(NAMES) + list(totals):
                row = g[(g["check"] == c.name) & (g["metric"] == m)].iloc[0]
                want = getattr(c.metrics, m) if m in NAMES else totals[m].error_percent
                if m in totals:  # the totals themselves ride along
                    assert row["measured"] == pytest.approx(totals[m].measured, rel=1e-12)
                    assert row["simulated"] == pytest.approx(totals[m].simulated, rel=1e-12)
                assert row["check_verdict"] == ref.verdict.checks[c.name].state
                # another process may sum in another order (BLAS threads): equal to the last bits; the
                # offset b = mean(y) - a mean(x) cancels, so its last bits are those of the signal's scale
                atol = 1e-12 * float(np.nanmax(np.abs(c.experiment))) if m == "offset" else 1e-15
                assert row["value"] == pytest.approx(want, rel=1e-12, abs=atol, nan_ok=True)
                assert row["verdict"] == verdicts[(c.name, m)] if (c.name, m) in verdicts else pd.isna(row["verdict"])
                assert row["status"] == c.status
        assert g["sha256"].iloc[0] == ref.sha256
        assert g["run_passed"].all() == ref.passed
    assert df[df["run"] == str(runs / "r0.mcap")]["cycle"].iloc[0] == "ece15"  # from the MCAP metadata


def test_unreadable_run_is_a_row_with_validates_message(campaign, cli):
    d, runs, s, df = campaign
    bad = str(runs / "bad.mcap")
    row = df[df["run"] == bad]
    assert list(row["status"]) == ["error"]
    code, out, err = cli("validate", bad)
    assert code == 2
    assert row["reason"].iloc[0] == err.strip()
    assert s.unreadable == [(bad, err.strip())] and len(s.passed) == 4 and not s.ok


def test_rerun_skips_what_is_done_and_force_redoes(campaign):
    from hevval.campaign.orchestrate import validate_campaign
    from hevval.campaign.results import read_results
    from hevval.campaign.settings import ValidateSettings

    d, runs, s0, df0 = campaign
    before = sorted(p.stat().st_mtime_ns for p in (d / "res").rglob("*.parquet"))
    s = validate_campaign([str(runs / "*.mcap"), str(runs / "*.csv.gz")], ValidateSettings(), d / "res", workers=1)
    # the unreadable run is tried again; the four done keep the verdict stored for them
    assert s.skipped == 4 and s.unreadable and sorted(s.passed) == sorted(s0.passed)
    # earlier partitions are untouched: a campaign only adds its own
    assert sorted(p.stat().st_mtime_ns for p in (d / "res").rglob("*.parquet"))[:len(before)] == before
    # a changed setting is a new key: the run is validated again
    gates = d / "strict.toml"
    gates.write_text("[fuel_rate]\nr2 = { min = 0.9999 }\n")
    s2 = validate_campaign([str(runs / "r0.mcap")], ValidateSettings(gates=str(gates)), d / "res", workers=1)
    assert s2.skipped == 0 and s2.failed == [str(runs / "r0.mcap")]
    s3 = validate_campaign([str(runs / "r0.mcap")], ValidateSettings(), d / "res", workers=1, force=True)
    assert s3.skipped == 0 and s3.passed == [str(runs / "r0.mcap")]
    assert read_results(d / "res")["campaign"].nunique() == 4


def test_settings_fingerprint_covers_files_in_vehicle_subfolders(tmp_path):
    from hevval.campaign.settings import ValidateSettings
    from hevval.models.params import default_vehicle_dir

    veh = tmp_path / "bus"
    shutil.copytree(default_vehicle_dir(), veh)
    (veh / "maps").mkdir()
    (veh / "maps" / "extra.csv").write_text("a,b\n1,2\n")
    f1 = ValidateSettings(vehicle=str(veh)).resolved().fingerprint
    (veh / "maps" / "extra.csv").write_text("a,b\n1,2.6\n")
    assert ValidateSettings(vehicle=str(veh)).resolved().fingerprint != f1


def test_cli_exit_codes_junit_and_html(tmp_path, cli):
    import junitparser

    runs = _runs(tmp_path / "runs", 2)
    gates = tmp_path / "strict.toml"
    gates.write_text("[fuel_rate]\nr2 = { min = 0.9999 }\n")
    code, out, err = cli("campaign", "validate", str(tmp_path / "nothing" / "*.mcap"), "-o", tmp_path / "x")
    assert code == 2 and "no run matches" in err and not (tmp_path / "x").exists()
    code, out, err = cli("campaign", "validate", str(runs / "*.mcap"), "-o", tmp_path / "res", "--gates", gates,
                         "--workers", "1", "--junit", tmp_path / "c.xml", "--html", tmp_path / "c.html",
                         "--reports", tmp_path / "reports")
    assert code == 1, err
    assert "2 failed a gate" in out and str(runs / "r0.mcap") in out
    xml = junitparser.JUnitXml.fromfile(str(tmp_path / "c.xml"))
    suites = list(xml)
    assert sorted(s.name for s in suites) == [str(runs / "r0.mcap"), str(runs / "r1.mcap")]
    assert all(s.failures == 1 for s in suites)  # the one strict gate
    page = (tmp_path / "c.html").read_text()
    assert 'id="fig-matrix"' in page and "fig-dist-fuel_rate-r2" in page
    assert "http://" not in page.split("<script>")[0] and "Content-Security-Policy" in page
    reports = sorted((tmp_path / "reports").glob("*.html"))
    assert len(reports) == 2 and all(f'href="reports/{p.name}"' in page for p in reports)
    code, out, err = cli("campaign", "report", tmp_path / "res", "--group-by", "cycle",
                         "--html", tmp_path / "t.html", "--since", "2000-01-01")
    assert code == 1 and "2 runs: 0 passed, 2 failed a gate" in out
    code, out, err = cli("campaign", "report", tmp_path / "res", "--group-by", "nonsense")
    assert code == 2 and "unknown column" in err
    code, out, err = cli("campaign", "report", tmp_path / "res", "--since", "2099-01-01")
    assert code == 0 and out.startswith("0 runs")  # no run started that late


def test_folder_of_another_version_is_refused_unless_forced(tmp_path, cli):
    from hevval.campaign.results import MANIFEST, read_results

    runs = _runs(tmp_path / "runs", 1)
    code, _, err = cli("campaign", "validate", str(runs / "*.mcap"), "-o", tmp_path / "res", "--workers", "1")
    assert code == 0, err
    man = tmp_path / "res" / MANIFEST
    doc = json.loads(man.read_text())
    man.write_text(json.dumps({**doc, "hevval_version": "0.0.1"}))
    code, _, err = cli("campaign", "validate", str(runs / "*.mcap"), "-o", tmp_path / "res", "--workers", "1")
    assert code == 2 and "written by hevval 0.0.1" in err
    code, _, err = cli("campaign", "validate", str(runs / "*.mcap"), "-o", tmp_path / "res", "--workers", "1", "--force")
    assert code == 0, err
    assert len(read_results(tmp_path / "res")) > 0  # same schema: read whichever version wrote it
    man.write_text(json.dumps({**doc, "schema_version": 99}))
    code, _, err = cli("campaign", "validate", str(runs / "*.mcap"), "-o", tmp_path / "res", "--force")
    assert code == 2 and "schema version 99" in err
    code, _, err = cli("campaign", "report", tmp_path / "res")
    assert code == 2 and "schema version 99" in err
    (tmp_path / "file").write_text("x")
    code, _, err = cli("campaign", "validate", str(runs / "*.mcap"), "-o", tmp_path / "file")
    assert code == 2 and "existing file" in err
    code, _, err = cli("campaign", "validate", str(runs / "*.mcap"), "-o", tmp_path / "no" / "such" / "res")
    assert code == 2 and not (tmp_path / "no").exists()


def test_dead_worker_is_retried_once_then_recorded(tmp_path):
    import _campaign_jobs

    from hevval.campaign.orchestrate import validate_campaign
    from hevval.campaign.settings import ValidateSettings

    runs = _runs(tmp_path / "runs", 1)
    shutil.copy(ECE, runs / "die.mcap")
    shutil.copy(ECE, runs / "once.mcap")
    s = validate_campaign([str(runs / "*.mcap")], ValidateSettings(), tmp_path / "res", workers=2,
                          job=_campaign_jobs.dies_on_marked_runs)
    assert sorted(Path(p).name for p in s.passed) == ["once.mcap", "r0.mcap"]
    assert [(Path(p).name, "died" in m and "2 attempts" in m) for p, m in s.unreadable] == [("die.mcap", True)]


def test_ctrl_c_keeps_finished_runs_and_a_rerun_continues(tmp_path):
    runs = _runs(tmp_path / "runs", 6)
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROOT / 'tests')!r})
        import _campaign_jobs
        from hevval.campaign.orchestrate import validate_campaign
        from hevval.campaign.settings import ValidateSettings
        if __name__ == "__main__":
            try:
                validate_campaign([{str(runs / '*.mcap')!r}], ValidateSettings(), {str(tmp_path / 'res')!r},
                                  workers=1, job=_campaign_jobs.interrupts_parent_on_third)
            except KeyboardInterrupt:
                sys.exit(130)
        """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert p.returncode == 130, p.stderr
    from hevval.campaign.orchestrate import validate_campaign
    from hevval.campaign.results import read_results
    from hevval.campaign.settings import ValidateSettings

    kept = set(read_results(tmp_path / "res")["run"])
    assert {str(runs / f"r{i}.mcap") for i in range(2)} <= kept and len(kept) < 6
    s = validate_campaign([str(runs / "*.mcap")], ValidateSettings(), tmp_path / "res", workers=1)
    # the runs kept are skipped with their stored verdict, the rest validated now: all six pass
    assert s.skipped == len(kept) and len(s.passed) == 6
    assert not list(tmp_path.rglob("*.tmp"))  # no half-written part


def test_ctrl_c_exit_code_130(monkeypatch, tmp_path, cli):
    from hevval.campaign import orchestrate

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(orchestrate, "validate_campaign", interrupted)
    code, _, err = cli("campaign", "validate", str(ECE), "-o", tmp_path / "res")
    assert code == 130 and "run the same command to continue" in err


def test_dask_local_cluster_gives_the_local_pools_table(campaign, tmp_path):
    pytest.importorskip("distributed")
    from hevval.campaign.orchestrate import validate_campaign
    from hevval.campaign.results import read_results
    from hevval.campaign.settings import ValidateSettings

    d, runs, s0, df0 = campaign
    s = validate_campaign([str(runs / "*.mcap"), str(runs / "*.csv.gz")], ValidateSettings(), tmp_path / "res",
                          workers=2, scheduler="local")
    assert len(s.passed) == 4 and len(s.unreadable) == 1
    pd.testing.assert_frame_equal(_sorted(read_results(tmp_path / "res")), _sorted(df0[df0["campaign"] == df0["campaign"].min()]))


def test_fsspec_urls_are_read_through_fsspec(tmp_path):
    pytest.importorskip("fsspec")
    from hevval.campaign.job import validate_job
    from hevval.campaign.settings import ValidateSettings, expand_runs

    runs = _runs(tmp_path / "runs", 1)
    urls = expand_runs([f"file://{runs}/*.mcap"])
    assert urls == [f"file://{runs / 'r0.mcap'}"]
    s = ValidateSettings().resolved()
    rows = validate_job(urls[0], s)
    local = validate_job(str(runs / "r0.mcap"), s)
    assert [r["value"] for r in rows] == pytest.approx([r["value"] for r in local], nan_ok=True)
    assert rows[0]["run"] == urls[0]


def test_campaign_html_renders_in_chromium_without_errors_or_requests(campaign, tmp_path):
    import time

    from test_report_html import CHROMIUM, DevTools, Page

    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    from hevval.campaign.report import write_html

    d, runs, s, df = campaign
    out = tmp_path / "campaign.html"
    write_html(df, out, group_by=["cycle"])
    dt = DevTools()
    try:
        page = Page(dt)
        page.call("Page.navigate", {"url": out.resolve().as_uri()})
        deadline, state = time.monotonic() + 25, None
        while time.monotonic() < deadline:
            state = page.eval("window.hevval ? JSON.stringify(window.hevval) : null")
            if state and (json.loads(state)["ready"] or json.loads(state)["errors"]):
                break
            time.sleep(0.2)
        dt.pump(0.5)
        state = json.loads(state)
        assert state["errors"] == [] and state["ready"] and state["rendered"] == state["total"] > 3
        urls = [e["request"]["url"] for e in page.events("Network.requestWillBeSent")]
        assert [u for u in urls if u != out.resolve().as_uri() and not u.startswith(("data:", "blob:"))] == []
        # one matrix cell per run and check: 5 runs (one unreadable) x 6 checks
        cells = page.eval("JSON.stringify(document.getElementById('fig-matrix').data[0].z)")
        z = json.loads(cells)
        assert len(z) == 5 and all(len(r) == 6 for r in z) and sum(v == 4 for r in z for v in r) == 6
    finally:
        dt.close()


def test_the_documented_pandas_query_runs(campaign):
    import re

    from hevval.campaign.results import read_results

    d, runs, s, _ = campaign
    df = read_results(d / "res")  # other tests add campaigns to this folder
    doc = (ROOT / "docs" / "campaign.md").read_text()
    block = re.search(r"Reading it back.*?```python\n(.*?)```", doc, re.S).group(1)
    env = {}
    exec(block.replace('"results/"', repr(str(d / "res") + "/")), env)
    assert set(env["failed"].index.get_level_values(0)) <= {c for c in df["check"].dropna()}
    assert len(env["df"]) == len(df) and len(env["since"]) == int((df["start_time"] >= pd.Timestamp("2026-12-01", tz="UTC").timestamp()).sum())


def test_real_bev_logs_with_checks_and_soc0_equal_validate_file(tmp_path, cli):
    from hevval.campaign.results import read_results
    from hevval.validation.pipeline import validate_file

    bev = ROOT / "datasets" / "realdata" / "motives_bev"
    veh = ROOT / "datasets" / "vehicles" / "motives_bev"
    args = ("--mapping", bev / "mapping.toml", "--vehicle", veh, "--checks", "battery_voltage", "--soc0", "ocv")
    code, out, err = cli("campaign", "validate", str(bev / "*.csv.gz"), "-o", tmp_path / "res", "--workers", "1", *args)
    df = read_results(tmp_path / "res")
    assert set(df["check"]) == {"battery_voltage"}
    for run in sorted(set(df["run"])):
        ref = validate_file(run, mapping=bev / "mapping.toml", vehicle_dir=veh, checks="battery_voltage", soc0="ocv")
        got = df[(df["run"] == run) & (df["metric"] == "r2")]["value"].iloc[0]
        assert got == pytest.approx(ref.check("battery_voltage").metrics.r2, rel=1e-12)
        assert bool(df[df["run"] == run]["run_passed"].iloc[0]) == ref.passed
    assert code == (0 if df["run_passed"].all() else 1)
    code, out, err = cli("campaign", "validate", str(bev / "*.csv.gz"), "-o", tmp_path / "res2", "--soc0", "full")
    assert code == 2 and "--soc0" in err and not (tmp_path / "res2").exists()


def test_a_bug_in_a_task_is_recorded_and_the_campaign_goes_on_then_exits_3(tmp_path, monkeypatch, cli):
    import _campaign_jobs

    from hevval.campaign import orchestrate

    runs = _runs(tmp_path / "runs", 1)
    shutil.copy(ECE, runs / "bug.mcap")

    orig = orchestrate.validate_campaign
    monkeypatch.setattr(orchestrate, "validate_campaign",
                        lambda *a, **k: orig(*a, **{**k, "job": _campaign_jobs.buggy_on_marked_runs}))
    code, out, err = cli("campaign", "validate", str(runs / "*.mcap"), "-o", tmp_path / "res", "--workers", "1")
    assert code == 3
    assert "1 passed" in out
    assert err.strip().startswith("hevval hit a bug on 1 run(s), first: hevval hit a bug on") and "ZeroDivisionError" in err


def test_workers_share_the_cores_instead_of_each_taking_all(monkeypatch):
    import _campaign_jobs

    from hevval.campaign import runner

    for var in runner._THREAD_VARS:
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(runner, "default_workers", lambda: 4)
    got = []
    runner.run_local(["a", "b"], _campaign_jobs.blas_threads, None, lambda item, rows: got.extend(rows),
                     lambda item, msg: [{"run": item, "threads": msg}], workers=2)
    assert sorted(r["threads"] for r in got) == [2, 2]  # 4 cores / 2 workers
