"""HTML reports written several to a folder share one plotly.js file (campaign --reports), a single
report stays self-contained, both render in headless Chromium; the campaign page's fixes: a
constant metric's distribution is one thin bar on the right side of its gate, metric axes carry
the check's unit, and the "worst runs" link always has its section."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import pandas as pd
import pytest

import report_results
from conftest import ROOT
from hevval.report import html_report as H
from test_report_html import DevTools, Page, needs_chromium

ECE = ROOT / "datasets" / "bench" / "ece15_bench.mcap"


def _state(path: Path):
    dt = DevTools()
    try:
        page = Page(dt)
        page.call("Page.navigate", {"url": path.resolve().as_uri()})
        deadline, state = time.monotonic() + 25, None
        while time.monotonic() < deadline:
            raw = page.eval("window.hevval ? JSON.stringify(window.hevval) : null")
            state = json.loads(raw) if raw else None
            if state and (state["ready"] or state["errors"]):
                break
            time.sleep(0.2)
        dt.pump(0.3)
        urls = [e["request"]["url"] for e in page.events("Network.requestWillBeSent")]
        return state, urls
    finally:
        dt.close()


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    from typer.testing import CliRunner

    from hevval.cli import app

    d = tmp_path_factory.mktemp("campaign")
    (d / "runs").mkdir()
    for i in range(3):
        shutil.copy(ECE, d / "runs" / f"r{i}.mcap")
    strict = d / "strict.toml"  # every run fails one gate: all three are "worst runs" with reports
    strict.write_text("[fuel_rate]\nr2 = { min = 0.9999 }\n")
    res = CliRunner().invoke(app, ["campaign", "validate", str(d / "runs" / "*.mcap"), "-o", str(d / "res"),
                                   "--gates", str(strict), "--workers", "1", "--html", str(d / "c.html"),
                                   "--reports", str(d / "reports")])
    assert res.exit_code == 1, res.output
    return d


def test_reports_in_one_folder_share_one_plotly_file(campaign):
    from plotly.offline import get_plotlyjs

    folder = campaign / "reports"
    js = sorted(folder.glob("plotly-*.min.js"))
    assert [p.name for p in js] == [H.plotly_file_name()]
    assert js[0].read_text() == get_plotlyjs()
    pages = sorted(folder.glob("*.html"))
    assert len(pages) == 3  # the three runs' reports
    for p in pages:
        text = p.read_text()
        assert f'<script src="{js[0].name}"></script>' in text
        assert len(text) < len(get_plotlyjs()) / 2, p.name  # plotly.js is not inside
    total = sum(p.stat().st_size for p in folder.iterdir())
    assert total < 2 * js[0].stat().st_size  # N reports cost about one plotly.js, not N


def test_a_single_report_stays_self_contained(tmp_path):
    out = tmp_path / "one.html"
    H.write(report_results.mixed_result(), out)
    text = out.read_text()
    assert "<script src=" not in text and H.CSP in text
    assert not list(tmp_path.glob("plotly-*"))


def test_shared_plotly_is_written_once_and_kept(tmp_path):
    name = H.shared_plotly(tmp_path)
    stamp = (tmp_path / name).stat().st_mtime_ns
    assert H.shared_plotly(tmp_path) == name and (tmp_path / name).stat().st_mtime_ns == stamp


@needs_chromium
def test_a_shared_report_renders_its_figures_in_chromium(campaign):
    page = sorted((campaign / "reports").glob("*.html"))[0]
    state, urls = _state(page)
    assert state is not None and state["errors"] == [] and state["ready"], state
    assert state["rendered"] == state["total"] > 0
    js = (campaign / "reports" / H.plotly_file_name()).resolve().as_uri()
    assert js in urls and all(u.startswith(("file:", "data:", "blob:")) for u in urls)


@needs_chromium
def test_the_shared_plotly_is_what_draws(campaign, tmp_path):
    # negative control: without the file beside it, the same page draws nothing
    page = sorted((campaign / "reports").glob("*.html"))[0]
    lone = tmp_path / page.name
    shutil.copy(page, lone)
    state, _ = _state(lone)
    assert state is None or not state["ready"] or state["rendered"] < state["total"]


# -- the campaign page ----------------------------------------------------------------------
def _rows(values, metric="coverage", check="soc", lo=0.99, hi=float("nan")):
    from hevval.campaign.job import COLUMNS

    rows = []
    for i, v in enumerate(values):
        r = {c: None for c in COLUMNS}
        ok = not (v < lo) and not (v > hi)  # NaN bounds hold nothing back
        r.update(run=f"/runs/r{i}.mcap", check=check, metric=metric, value=v, gate_min=lo, gate_max=hi,
                 verdict="pass" if ok else "fail", status="ok", campaign="c1", hevval_version="x",
                 start_time=float("nan"), sha256="0" * 64)
        rows.append(r)
    return pd.DataFrame(rows)


def _figure(page: str, fid: str):
    figures = json.loads(page.split('id="hevval-figures">')[1].split("</script>")[0])
    return next(f for f in figures if f["id"] == fid)


def test_a_constant_metric_is_one_thin_bar_on_its_side_of_the_gate():
    from hevval.campaign.report import render_html

    page = render_html(_rows([1.0] * 20))
    fig = _figure(page, "fig-dist-soc-coverage")
    (bar,) = fig["data"]
    assert bar["type"] == "bar" and bar["x"] == [1.0] and bar["y"] == [20]
    lo, hi = fig["layout"]["xaxis"]["range"]
    left, right = bar["x"][0] - bar["width"][0] / 2, bar["x"][0] + bar["width"][0] / 2
    assert left > 0.99  # the bar does not straddle the gate line at 0.99
    assert lo < 0.99 < left and right < hi  # and the axis shows both


def test_metric_axes_carry_the_checks_unit_and_worst_runs_always_has_its_section():
    from hevval.campaign.report import render_html

    values = [0.5, 0.7, 0.9, 1.1, 1.3]
    page = render_html(_rows(values, metric="sdfe", check="battery_voltage", lo=float("nan"), hi=8.0))
    fig = _figure(page, "fig-dist-battery_voltage-sdfe")
    assert fig["layout"]["xaxis"]["title"]["text"] == "sdfe [V]"
    (bar,) = fig["data"]
    assert sum(bar["y"]) == len(values)
    assert 'href="#worst"' in page and 'id="worst"' in page  # some failed: the table
    passing = render_html(_rows([1.0, 1.0]))
    assert 'href="#worst"' in passing and 'id="worst"' in passing and "No run failed a gate" in passing


def test_the_campaign_page_alone_stays_self_contained(campaign):
    text = (campaign / "c.html").read_text()
    assert "<script src=" not in text and H.CSP in text
