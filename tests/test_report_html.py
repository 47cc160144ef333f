"""HTML report: self-contained, renders in headless Chromium with no console error and no
network request, every check's figures drawn, not blank, under 10 MB for the 1314 s CTCBC bench run.

The browser is driven over the Chrome DevTools protocol on ``--remote-debugging-pipe``
(NUL-delimited JSON on file descriptors 3 and 4), so no websocket client is needed.
"""

from __future__ import annotations

import base64
import contextlib
import fcntl
import json
import os
import re
import select
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

import report_results
from hevval.report import html_report as html
from hevval.report import write_outputs
from hevval.report.sections import Plot, Section, Series, Table
from hevval.validation.result import OK

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")


# -- a minimal DevTools client over a pipe ------------------------------------------------

class DevTools:
    def __init__(self, timeout: float = 30.0):
        self.profile = tempfile.mkdtemp(prefix="hevval-chromium-")
        to_child_r, self._w = os.pipe()
        self._r, from_child_w = os.pipe()
        # the child reads commands on fd 3 and writes replies and events on fd 4
        # above 3 and 4, so that wiring them onto 3 and 4 in the child cannot clobber one another
        hi_r, hi_w = (fcntl.fcntl(fd, fcntl.F_DUPFD, 100) for fd in (to_child_r, from_child_w))

        def wire():
            os.dup2(hi_r, 3)
            os.dup2(hi_w, 4)

        args = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-extensions", "--disable-default-apps", "--mute-audio", "--hide-scrollbars",
                "--host-resolver-rules=MAP * ~NOTFOUND",  # even a request that slipped through goes nowhere
                "--remote-debugging-pipe", f"--user-data-dir={self.profile}", "about:blank"]
        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, preexec_fn=wire, pass_fds=(3, 4),
                                     start_new_session=True)
        for fd in (to_child_r, from_child_w, hi_r, hi_w):
            os.close(fd)
        self.timeout = timeout
        self._buf = b""
        self._id = 0
        self.events: list[dict] = []

    def close(self):
        with contextlib.suppress(Exception):
            self.call("Browser.close", timeout=5)
        with contextlib.suppress(Exception):
            self.proc.wait(timeout=5)
        if self.proc.poll() is None:  # our browser and its helpers, by their process group
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=5)
        for fd in (self._r, self._w):
            with contextlib.suppress(OSError):
                os.close(fd)
        shutil.rmtree(self.profile, ignore_errors=True)

    def _read(self, deadline: float) -> dict:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("no message from chromium")
            ready, _, _ = select.select([self._r], [], [], left)
            if ready:
                chunk = os.read(self._r, 1 << 20)
                if not chunk:
                    raise RuntimeError("chromium closed the DevTools pipe")
                self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method: str, params: dict | None = None, session: str | None = None, timeout: float | None = None):
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + (timeout or self.timeout)
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def pump(self, seconds: float):
        """Collect events for ``seconds``."""
        deadline = time.monotonic() + seconds
        with contextlib.suppress(TimeoutError):
            while True:
                self.events.append(self._read(deadline))


class Page:
    def __init__(self, dt: DevTools, width=1400, height=1000):
        self.dt = dt
        target = dt.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        self.session = dt.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Runtime", "Log", "Network", "Page"):
            self.call(f"{domain}.enable")
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})

    def call(self, method, params=None, timeout=None):
        return self.dt.call(method, params, self.session, timeout)

    def eval(self, expr: str):
        r = self.call("Runtime.evaluate", {"expression": expr, "returnByValue": True, "awaitPromise": True})
        if "exceptionDetails" in r:
            raise RuntimeError(f"{expr}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def events(self, method: str) -> list[dict]:
        return [e["params"] for e in self.dt.events if e.get("method") == method and e.get("sessionId") == self.session]

    def screenshot(self, clip: dict | None = None) -> bytes:
        params = {"format": "png", "captureBeyondViewport": True}
        if clip:
            params["clip"] = {**clip, "scale": 1}
        return base64.b64decode(self.call("Page.captureScreenshot", params, timeout=60)["data"])


def decode_png(data: bytes) -> np.ndarray:
    """Screenshot as an RGB array (Pillow comes with rerun-sdk)."""
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def _colour_share(img: np.ndarray, hex_colour: str, tol: int = 40) -> float:
    rgb = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)])
    return float(np.mean(np.all(np.abs(img.astype(int) - rgb) <= tol, axis=-1)))


# -- fixtures ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def report(tmp_path_factory):
    result = report_results.mixed_result()
    out = tmp_path_factory.mktemp("html") / "report.html"
    sections = [Section("compare", "Energy (as Table 5) and control signals (as Fig. 14)",
                        text="an extra section as hevval compare passes it",
                        tables=(Table("energy", ("quantity", "bench", "simulation"), (("fuel [kg]", 1.5, 1.45),)),),
                        plots=(Plot("torque_cmd", "engine torque command", "engine torque", "N m", result.t,
                                    (Series("bench", result.run["engine.torque"], "experiment"),
                                     Series("simulation", 0.9 * result.run["engine.torque"], "simulation"))),))]
    html.write(result, out, sections=sections)
    return result, out


@pytest.fixture(scope="module")
def browser(report):
    result, out = report
    dt = DevTools()
    try:
        page = Page(dt)
        page.call("Page.navigate", {"url": out.resolve().as_uri()})
        deadline = time.monotonic() + 25
        state = None
        while time.monotonic() < deadline:
            state = page.eval("window.hevval ? JSON.stringify(window.hevval) : null")
            if state and (json.loads(state)["ready"] or json.loads(state)["errors"]):
                break
            time.sleep(0.2)
        dt.pump(0.5)  # late console messages and requests
        yield result, out, page, json.loads(state) if state else None
    finally:
        dt.close()


# -- tests ---------------------------------------------------------------------------------

@needs_chromium
def test_renders_every_figure_without_errors(browser):
    result, out, page, state = browser
    assert state is not None, "the report script never ran"
    assert state["errors"] == [] and state["ready"], state
    assert state["rendered"] == state["total"] > 0


@needs_chromium
def test_no_console_errors(browser):
    _, _, page, _ = browser
    console = [e for e in page.events("Runtime.consoleAPICalled") if e["type"] in ("error", "assert")]
    exceptions = page.events("Runtime.exceptionThrown")
    logs = [e["entry"] for e in page.events("Log.entryAdded") if e["entry"]["level"] == "error"]
    assert not console and not exceptions and not logs, (console, exceptions, logs)


@needs_chromium
def test_nothing_is_fetched(browser):
    _, out, page, _ = browser
    urls = [e["request"]["url"] for e in page.events("Network.requestWillBeSent")]
    assert out.resolve().as_uri() in urls  # the listener works: it saw the page itself
    others = [u for u in urls if u != out.resolve().as_uri() and not u.startswith(("data:", "blob:"))]
    assert others == []
    failed = page.events("Network.loadingFailed")
    assert failed == []


@needs_chromium
def test_the_harness_sees_requests_and_console_errors(tmp_path):
    # negative control: a page that tries to fetch and logs an error is caught by the same listeners
    # (the host resolver maps every name to nothing, so the request never leaves the machine)
    bad = tmp_path / "bad.html"
    bad.write_text('<!DOCTYPE html><html><body><img src="http://hevval-test.invalid/x.png">'
                   '<script>console.error("boom")</script></body></html>')
    dt = DevTools()
    try:
        page = Page(dt)
        page.call("Page.navigate", {"url": bad.as_uri()})
        dt.pump(1.5)
        urls = [e["request"]["url"] for e in page.events("Network.requestWillBeSent")]
        assert "http://hevval-test.invalid/x.png" in urls
        assert any(e["type"] == "error" for e in page.events("Runtime.consoleAPICalled"))
    finally:
        dt.close()


@needs_chromium
def test_every_check_has_its_figures(browser):
    result, _, page, _ = browser
    figs = json.loads(page.eval("""JSON.stringify(Array.from(document.querySelectorAll('.js-plotly-plot')).map(
        gd => ({id: gd.id, section: gd.closest('section').id, traces: gd.data.map(t => ({name: t.name,
        n: (t.y || []).length})), svg: gd.querySelectorAll('.main-svg').length,
        paths: gd.querySelectorAll('.scatterlayer path.js-line, .scatterlayer path.point').length,
        xtitle: (gd.layout.xaxis.title || {}).text, ytitle: (gd.layout.yaxis.title || {}).text,
        invalid: Plotly.validate(gd.data.map(t => Object.assign({}, t, ...['x', 'y'].filter(k => ArrayBuffer.isView(t[k]))
            .map(k => ({[k]: Array.from(t[k])})))), JSON.parse(JSON.stringify(gd.layout))) || []})))"""))
    by_id = {f["id"]: f for f in figs}
    ran = [c for c in result.checks if c.status == OK]
    assert len(ran) >= 5
    for c in ran:
        n = c.t.size  # each check on its own window
        ov, rs, sc = (by_id[f"fig-{c.name}-{k}"] for k in ("overlay", "residual", "scatter"))
        assert ov["section"] == rs["section"] == sc["section"] == f"check-{c.name}"
        assert [(t["name"], t["n"]) for t in ov["traces"]][:2] == [("experiment", n), ("simulation", n)]
        if c.points is not None:  # an output logged sparser than the grid: its scored instants as markers
            k = int(np.isfinite(c.points[1]).sum())
            assert [(t["name"], t["n"]) for t in ov["traces"]][2:] == [(f"logged samples scored ({k})", k)]
        else:
            assert len(ov["traces"]) == 2
        assert rs["traces"][0]["n"] == n
        names = [t["name"] for t in sc["traces"]]
        assert names[1] == "1:1" and names[2].startswith("fit Y = ") and sc["traces"][0]["n"] <= html.MAX_SCATTER_POINTS
        for f in (ov, rs, sc):
            assert f["svg"] >= 1 and f["paths"] >= 1 and f["invalid"] == [], f
            assert re.search(r"\[.+\]", f["xtitle"]) and re.search(r"\[.+\]", f["ytitle"]), f  # units on both axes
        assert ov["xtitle"] == "time [s]"
    skipped = [c for c in result.checks if c.status != OK]
    assert skipped and all(f"fig-{c.name}-overlay" not in by_id for c in skipped)
    text = page.eval("document.body.innerText")
    assert all(c.reason in text for c in skipped)
    d = by_id["fig-drivability"]
    assert {"speed (filtered)", "acceleration", "jerk", "gear"} <= {t["name"] for t in d["traces"]}
    assert "-3 dB at 4 Hz" in page.eval("document.getElementById('drivability').innerText")
    assert by_id["fig-compare-torque_cmd"]["traces"][0]["n"] == result.t.size


@needs_chromium
def test_screenshot_is_not_blank_and_shows_both_series(browser, tmp_path):
    result, _, page, _ = browser
    png = page.screenshot()
    (tmp_path / "report.png").write_bytes(png)
    full = decode_png(png)
    assert full.shape[0] > 2000 and full.shape[1] >= 1000
    assert np.mean(np.any(full < 235, axis=-1)) > 0.03  # ink on the page
    assert len(np.unique(full.reshape(-1, 3)[::37], axis=0)) > 100
    rect = json.loads(page.eval("""JSON.stringify((r => ({x: r.left + scrollX, y: r.top + scrollY,
        width: r.width, height: r.height}))(document.getElementById('fig-battery_voltage-overlay')
        .getBoundingClientRect()))"""))
    fig = decode_png(page.screenshot(rect))
    assert _colour_share(fig, html.COLOURS["experiment"]) > 0.003
    assert _colour_share(fig, html.COLOURS["simulation"]) > 0.002


def test_self_contained_and_under_10_mb(report):
    from lxml import html as lh

    result, out = report
    size = out.stat().st_size
    assert size < 10 * 1024 * 1024, size
    doc = lh.fromstring(out.read_bytes())
    assert doc.xpath("//link") == [] and doc.xpath("//iframe") == []
    for el in doc.xpath("//*[@src or @href]"):
        for attr in ("src", "href"):
            v = el.get(attr)
            assert v is None or v.startswith("#"), (el.tag, v)
    csp = doc.xpath("//meta[@http-equiv='Content-Security-Policy']/@content")[0]
    assert "default-src 'none'" in csp and "connect-src 'none'" in csp
    scripts = doc.xpath("//script")
    assert sum("plotly.js v" in (s.text or "")[:200] for s in scripts) == 1  # plotly.js inlined once
    text = out.read_text()
    assert result.sha256 in text and result.hevval_version in text and result.vehicle_name in text


def test_header_gates_and_table(report):
    from lxml import html as lh

    result, out = report
    doc = lh.fromstring(out.read_bytes())
    verdict = doc.xpath("//section[@id='gates']//p[contains(@class,'verdict')]")[0].text_content()
    failed = result.failed_gates
    assert verdict.startswith("FAIL") and f"{len(failed)} of {len(result.gates)}" in verdict
    rows = doc.xpath("//section[@id='table3']//tbody/tr")
    assert [r.xpath("td[1]")[0].text_content() for r in rows] == [c.name for c in result.checks]
    amt = next(r for r in rows if r.xpath("td[1]")[0].text_content() == "amt_torque")
    r2 = result.check("amt_torque").metrics.r2
    assert f"{r2:.4g}" in amt.text_content() and "FAIL r2, sdfe" in amt.text_content()
    for c in result.checks:
        assert doc.xpath(f"//section[@id='check-{c.name}']")


def test_large_run_scatter_is_thinned_but_overlay_is_not():
    result = report_results.sample_result()
    text = html.render(result)
    assert len(text.encode()) < 10 * 1024 * 1024  # the whole 1314 s run with drivability
    figs = json.loads(re.search(r'id="hevval-figures">(.*?)</script>', text, re.S).group(1))
    data = json.loads(re.search(r'id="hevval-data">(.*?)</script>', text, re.S).group(1))
    sc = next(f for f in figs if f["id"] == "fig-battery_voltage-scatter")
    stride = sc["data"][0]["x"]["stride"]
    n = result.check("battery_voltage").t.size
    assert -(-n // stride) <= html.MAX_SCATTER_POINTS < n
    ov = next(f for f in figs if f["id"] == "fig-battery_voltage-overlay")
    ref = ov["data"][0]["y"]["ref"]
    assert data[ref]["n"] == n and ov["data"][0]["dx"] == pytest.approx(1 / result.rate)
    assert ov["data"][0]["x0"] == pytest.approx(result.check("battery_voltage").t[0])
    # values survive the float32 encoding
    exp = np.frombuffer(base64.b64decode(data[ref]["b64"]), dtype="<f4")
    np.testing.assert_allclose(exp, result.check("battery_voltage").experiment, rtol=1e-6)
    # SI at the edge: the vehicle speed is drawn in km/h
    v = np.frombuffer(base64.b64decode(data["c/vehicle_speed/experiment"]["b64"]), dtype="<f4")
    np.testing.assert_allclose(v, 3.6 * result.check("vehicle_speed").experiment, rtol=1e-5, atol=1e-5)


def test_write_outputs_and_suffix_check(tmp_path):
    from hevval.core.errors import HevvalInputError

    result = report_results.sample_result()
    with pytest.raises(HevvalInputError):
        write_outputs(result, html=tmp_path / "r.pdf")
    assert not (tmp_path / "r.pdf").exists()
    write_outputs(result, html=tmp_path / "r.html")
    assert (tmp_path / "r.html").read_text().startswith("<!DOCTYPE html>")


def test_sections_only_report():
    t = np.arange(0, 10, 0.05)
    sec = Section("compare", "Energy", tables=(Table("energy", ("quantity", "bench"), (("fuel [kg]", 1.25),)),),
                  plots=(Plot("v", "speed", "vehicle speed", "m/s", t, (Series("bench", np.ones_like(t), "experiment"),)),))
    text = html.render(None, [sec], title="hevval compare: a vs b", provenance=[("simulation", "sim.mcap")])
    assert "hevval compare: a vs b" in text and "sim.mcap" in text and "fuel [kg]" in text
    figs = json.loads(re.search(r'id="hevval-figures">(.*?)</script>', text, re.S).group(1))
    assert [f["id"] for f in figs] == ["fig-compare-v"]
    assert figs[0]["layout"]["yaxis"]["title"]["text"] == "vehicle speed [km/h]"


def test_compare_result_becomes_energy_table_and_control_overlays(tmp_path):
    from lxml import html as lh

    r = report_results.compare_result()
    out = tmp_path / "compare.html"
    write_outputs(r, html=out)
    text = out.read_text()
    doc = lh.fromstring(text.encode())
    assert doc.xpath("//h1")[0].text_content().startswith("hevval compare: ")
    assert r.sha256_a in text and r.sha256_b in text
    energy = doc.xpath("//section[@id='section-energy']//tbody/tr")
    assert [row.xpath("td[1]")[0].text_content() for row in energy] == [e.description for e in r.energy]
    figs = {f["id"]: f for f in json.loads(re.search(r'id="hevval-figures">(.*?)</script>', text, re.S).group(1))}
    for fit in r.fits:
        f = figs[f"fig-control-{fit.channel}"]
        assert [t["name"] for t in f["data"]] == ["B (reference)", "A (under test)"]
    assert figs["fig-control-engine.throttle"]["layout"]["yaxis"]["title"]["text"] == "engine.throttle [%]"
    assert figs["fig-control-amt.gear_cmd"]["data"][0]["line"]["shape"] == "hv"  # a discrete signal as steps
    data = json.loads(re.search(r'id="hevval-data">(.*?)</script>', text, re.S).group(1))
    a = np.frombuffer(base64.b64decode(data["x/control/engine.throttle/A_under_test"]["b64"]), dtype="<f4")
    np.testing.assert_allclose(a, 100 * r.fits[1].a, rtol=1e-6)


def test_nan_samples_and_undefined_metrics_render(tmp_path):
    from dataclasses import replace

    from hevval.metrics.fit import fit_metrics

    base = report_results.sample_result()
    c = base.check("vehicle_speed")
    exp = c.experiment.copy()
    exp[100:200] = np.nan  # e.g. a speed undefined in neutral
    flat = np.full_like(base.check("soc").experiment, 3.0)  # a constant experiment: slope, R² and FIT undefined
    checks = [replace(c, experiment=exp, metrics=fit_metrics(exp, c.simulation, dt=0.05)),
              replace(base.check("soc"), experiment=flat, metrics=fit_metrics(flat, base.check("soc").simulation))]
    result = replace(base, checks=checks, gates=[], extras={})
    assert np.isnan(checks[1].metrics.slope)
    out = tmp_path / "nan.html"
    html.write(result, out)  # the figure specs are strict JSON: a NaN in them would raise here
    text = out.read_text()
    assert "no gates applied" in text and checks[1].metrics.reason in text
    figs = {f["id"]: f for f in json.loads(re.search(r'id="hevval-figures">(.*?)</script>', text, re.S).group(1))}
    assert [t["name"] for t in figs["fig-soc-scatter"]["data"]][1] == "1:1"
    assert not any(t["name"].startswith("fit") for t in figs["fig-soc-scatter"]["data"])
    assert any(t["name"].startswith("fit") for t in figs["fig-vehicle_speed-scatter"]["data"])
