"""Campaign reports, read only from the results table: HTML (pass/fail matrix, metric
distributions against their gates, worst runs, trends over start time) and JUnit.

Every verdict here is the one ``validate`` judged and the table stores (``run_passed``,
``nothing_validated``, ``check_verdict``: :mod:`hevval.validation.verdict`); nothing is
recomputed from the metrics.  Where a run was validated by several campaigns, the latest
campaign's rows count, and a later successful reading of a file supersedes the earlier rows
that could not read it (the same path, or the same path spelled relatively).
"""

from __future__ import annotations

import datetime as _dt
import math
import os
from pathlib import Path

PASS, FAIL, SKIPPED, ERROR, UNGATED = "pass", "fail", "skipped", "error", "ungated"
_STATE_CODE = {PASS: 0, UNGATED: 1, SKIPPED: 2, FAIL: 3, ERROR: 4}
_STATE_COLOUR = {PASS: "#2ca02c", UNGATED: "#9ecae1", SKIPPED: "#bbbbbb", FAIL: "#d62728", ERROR: "#222222"}


def _same_file_keys(run: str) -> set[str]:
    """Spellings of one local file: as written and absolute (a URL only as written)."""
    if "://" in str(run):
        return {str(run)}
    return {str(run), os.path.normpath(os.path.abspath(str(run)))}


def latest(df, since: str | None = None):
    """Rows of each run's latest campaign; ``since`` (ISO date) keeps runs that started then or later.

    A run is a file: rows of the same file under another spelling (relative and absolute, as a
    campaign started elsewhere wrote it) count as the same run, and only the latest campaign's rows
    of that file stay, so a later successful reading supersedes the rows that could not read it."""
    if df.empty:
        return df
    camp = df["campaign"].astype(str)
    last_of_run = camp.groupby(df["run"]).max()  # per run key (spelling): its latest campaign
    spellings = {run: _same_file_keys(run) for run in last_of_run.index}
    newest: dict = {}  # a spelling of a file -> the latest campaign that has rows for it
    for run, c in last_of_run.items():
        for k in spellings[run]:
            newest[k] = max(newest.get(k, c), c)
    keep = {run: max(newest[k] for k in keys) for run, keys in spellings.items()}
    df = df[camp.to_numpy() == df["run"].map(keep).to_numpy()]
    if since:
        try:
            t0 = _dt.datetime.fromisoformat(since)
        except ValueError:
            from hevval.core.errors import HevvalInputError

            raise HevvalInputError(None, f"--since: not an ISO date or time: {since!r}") from None
        if t0.tzinfo is None:
            t0 = t0.replace(tzinfo=_dt.timezone.utc)
        df = df[df["start_time"] >= t0.timestamp()]
    return df


def _stored(c, column: str):
    if column not in c.columns:
        return None
    v = c[column].dropna()
    return None if v.empty else v.iloc[0]


def states(df):
    """Per run and check: pass, fail, skipped, ungated (ran, no gate) or error (run unreadable),
    as stored (``check_verdict``); rows of a table written before that column existed are judged by
    the same rule (:func:`hevval.validation.verdict.check_state`) from their gate verdicts."""
    from hevval.validation.verdict import check_state

    out: dict[str, dict[str, str]] = {}
    for run, g in df.groupby("run", sort=True):
        if (g["status"] == "error").any():
            out[run] = {"*": ERROR}
            continue
        row = {}
        for check, c in g.groupby("check", sort=False):
            stored = _stored(c, "check_verdict")
            row[check] = stored if stored is not None else check_state(
                not (c["status"] == "skipped").all(), c["verdict"].dropna())
        out[run] = row
    return out


def run_states(df) -> dict[str, str]:
    """Per run its stored verdict: ``pass``, ``fail`` (a gate failed or nothing was validated) or ``error``."""
    out = {}
    for run, g in df.groupby("run", sort=True):
        if (g["status"] == "error").any():
            out[run] = ERROR
        else:
            out[run] = PASS if bool(g["run_passed"].iloc[0]) else FAIL
    return out


def nothing_validated(df) -> dict[str, str]:
    """Runs on which nothing was validated, with the stored reason."""
    out = {}
    if "nothing_validated" not in df.columns:
        return out
    for run, g in df.groupby("run", sort=True):
        why = _stored(g, "nothing_validated")
        if why:
            out[run] = str(why)
    return out


def worst_runs(df, n: int = 20) -> list[tuple[str, int, str]]:
    """(run, failed gates, what failed) of the ``n`` worst runs: unreadable first, then by failed gates
    (a run on which nothing was validated counts as failed, with the reason)."""
    rows = []
    nothing = nothing_validated(df)
    for run, g in df.groupby("run"):
        if (g["status"] == "error").any():
            rows.append((run, math.inf, str(g["reason"].iloc[0])))
            continue
        f = g[g["verdict"] == FAIL]
        if not f.empty:
            rows.append((run, len(f), ", ".join(f"{c}.{m}" for c, m in zip(f["check"], f["metric"]))))
        elif run in nothing:
            rows.append((run, 0, nothing[run]))
    rows.sort(key=lambda r: (-r[1], r[0]))
    return [(r, (-1 if k == math.inf else int(k)), w) for r, k, w in rows[:n]]


def _gated(df):
    """(check, metric) pairs that carry a gate, in table order."""
    g = df[df["verdict"].notna() & df["value"].notna()]
    return list(dict.fromkeys(zip(g["check"], g["metric"])))


def _metric_label(check: str, metric: str) -> str:
    """``metric [unit]``: the unit of the check's compared channel where the metric has it (SDFE in V)."""
    from hevval.core.channels import unit_of
    from hevval.report.json_report import metric_units
    from hevval.validation.checks import CHECKS

    out = next((c.output for c in CHECKS if c.name == check), None)
    unit = metric_units(unit_of(out) or "1").get(metric) if out else None
    return f"{metric} [{unit}]" if unit else metric


def _histogram(vals: list[float], bounds: list[float]):
    """Bars of a metric's distribution, and the x range to show with its gate lines.

    numpy's bin edges (Freedman-Diaconis / Sturges) over the values; a metric with one value for
    every run (coverage 1) is one thin bar at that value -- plotly's own binning would draw it one
    unit wide, straddling a gate line it is on one side of -- and the range always holds the
    gate lines."""
    import numpy as np

    v = np.asarray(vals, dtype=float)
    if v.size == 0:
        return [], None
    lo, hi = float(v.min()), float(v.max())
    pts = [lo, hi, *bounds]
    span = (max(pts) - min(pts)) or max(abs(lo), 1.0)
    if hi - lo <= 1e-12 * max(abs(lo), 1.0):
        width = span / 50
        trace = {"type": "bar", "x": [lo], "y": [int(v.size)], "width": [width],
                 "hovertemplate": f"all {v.size} runs: %{{x:.6g}}<extra></extra>"}
    else:
        edges = np.histogram_bin_edges(v, bins="auto")
        counts, edges = np.histogram(v, bins=edges)
        trace = {"type": "bar", "x": ((edges[:-1] + edges[1:]) / 2).tolist(), "y": counts.tolist(),
                 "width": np.diff(edges).tolist(), "hovertemplate": "%{x:.6g}: %{y} runs<extra></extra>"}
    pad = 0.08 * span
    return [trace], [min(pts) - pad, max(pts) + pad]


def render_html(df, title: str = "hevval campaign", reports: dict[str, str] | None = None,
                group_by: list[str] | None = None, since: str | None = None, plotly: str | None = None) -> str:
    """The campaign report as one self-contained HTML string.  ``reports`` maps a run to the
    link of its own HTML report; ``group_by`` colours the trends by those columns; ``plotly`` the
    name of a shared plotly.js beside the page (:func:`hevval.report.html_report.shared_plotly`)."""
    from hevval import __version__
    from hevval.report import html_report as H

    df = latest(df, since)
    e = H._e
    page = H.Page()
    st = states(df)
    verdict = run_states(df)
    runs = sorted(st)
    checks = list(dict.fromkeys(c for c in df["check"].dropna()))
    n_err = sum(1 for r in runs if verdict[r] == ERROR)
    n_fail = sum(1 for r in runs if verdict[r] == FAIL)
    body = [f"<header><h1>{e(title)}</h1><p>{len(runs)} runs: {len(runs) - n_fail - n_err} passed, "
            f"{n_fail} failed a gate, {n_err} could not be read; campaigns "
            f"{e(', '.join(sorted(df['campaign'].astype(str).unique())) if not df.empty else '-')}; "
            f"hevval {e(', '.join(sorted(df['hevval_version'].dropna().unique())) if not df.empty else __version__)}"
            "</p></header>"]
    if runs and checks:
        z = [[_STATE_CODE[st[r].get("*") or st[r].get(c, UNGATED)] for c in checks] for r in runs]
        text = [[st[r].get("*") or st[r].get(c, UNGATED) for c in checks] for r in runs]
        k = len(_STATE_CODE) - 1
        scale = _colour_steps()
        lay = H._layout("pass/fail matrix (runs x checks)", "check", "run", height=max(260, 18 * len(runs) + 120))
        lay["yaxis"].update(type="category", automargin=True)
        lay["xaxis"].update(type="category")
        body.append("<h2 id=\"matrix\">Pass/fail matrix</h2>" + page.figure("fig-matrix", [{
            "type": "heatmap", "z": z, "x": checks, "y": [Path(r).name for r in runs], "text": text,
            "hovertemplate": "%{y}<br>%{x}: %{text}<extra></extra>", "zmin": 0, "zmax": k,
            "colorscale": scale, "showscale": False, "xgap": 1, "ygap": 1}], lay))
        body.append("<p>" + " ".join(f'<span style="color:{_STATE_COLOUR[s]}">&#9632;</span> {s}'
                                     for s in _STATE_CODE) + "</p>")
    worst = worst_runs(df)
    if not worst:  # the navigation links here: the section is always there
        body.append("<h2 id=\"worst\">Worst runs</h2><p>No run failed a gate or could not be read.</p>")
    else:
        cells = []
        for run, nfail, what in worst:
            link = (reports or {}).get(run)
            name = f'<a href="{e(link)}">{e(run)}</a>' if link else e(run)
            cells.append(f"<tr><td>{name}</td><td>{'unreadable' if nfail < 0 else nfail}</td><td>{e(what)}</td></tr>")
        body.append("<h2 id=\"worst\">Worst runs</h2><table><tr><th>run</th><th>failed gates</th>"
                    "<th>what</th></tr>" + "".join(cells) + "</table>")
    ok = df[df["status"] == "ok"]
    body.append("<h2 id=\"distributions\">Metric distributions and gates</h2>")
    for check, metric in _gated(ok):
        g = ok[(ok["check"] == check) & (ok["metric"] == metric)]
        vals = [float(v) for v in g["value"] if math.isfinite(v)]
        label = _metric_label(check, metric)
        lay = H._layout(f"{check}: {label}", label, "runs", height=280)
        bounds = [float(b) for b in (g["gate_min"].iloc[0], g["gate_max"].iloc[0]) if math.isfinite(b)]
        shapes = [{"type": "line", "xref": "x", "yref": "paper", "x0": b, "x1": b, "y0": 0, "y1": 1,
                   "line": {"color": H.COLOURS["limit"], "dash": "dash"}} for b in bounds]
        lay["shapes"] = shapes
        traces, xrange = _histogram(vals, bounds)
        for tr in traces:
            tr.update(name=metric, marker={"color": H.COLOURS["experiment"]})
        if xrange is not None:
            lay["xaxis"]["range"] = xrange
        body.append(page.figure(f"fig-dist-{H.slug(check)}-{metric}", traces, lay))
    body.append("<h2 id=\"trends\">Trends over start time</h2>")
    has_time = ok["start_time"].notna().any() if not ok.empty else False
    if not has_time:
        body.append("<p>No run carries an absolute start time, so there is no trend to draw.</p>")
    for check, metric in (_gated(ok) if has_time else []):
        g = ok[(ok["check"] == check) & (ok["metric"] == metric) & ok["start_time"].notna()].sort_values("start_time")
        keys = [c for c in (group_by or []) if c in g.columns]
        groups = g.groupby(keys, dropna=False) if keys else [("all runs", g)]
        traces = []
        for i, (name, sub) in enumerate(groups):
            label = name if isinstance(name, str) else " / ".join(str(x) for x in (name if isinstance(name, tuple) else (name,)))
            traces.append({"type": "scatter", "mode": "markers", "name": label,
                           "x": [_dt.datetime.fromtimestamp(t, _dt.timezone.utc).isoformat() for t in sub["start_time"]],
                           "y": [float(v) for v in sub["value"]], "text": [Path(r).name for r in sub["run"]],
                           "marker": {"color": H._CYCLE[i % len(H._CYCLE)], "size": 6}})
        lay = H._layout(f"{check}: {_metric_label(check, metric)} over start time", "start time (UTC)",
                        _metric_label(check, metric), height=300)
        lay["xaxis"]["type"] = "date"
        lay["shapes"] = [{"type": "line", "xref": "paper", "yref": "y", "x0": 0, "x1": 1, "y0": b, "y1": b,
                          "line": {"color": H.COLOURS["limit"], "dash": "dash"}}
                         for b in (g["gate_min"].iloc[0], g["gate_max"].iloc[0]) if math.isfinite(b)]
        body.append(page.figure(f"fig-trend-{H.slug(check)}-{metric}", traces, lay))
    nav = "<nav>" + "".join(f'<a href="#{i}">{t}</a>' for i, t in (("matrix", "matrix"), ("worst", "worst runs"),
                                                                    ("distributions", "distributions"),
                                                                    ("trends", "trends"))) + "</nav>"
    body.insert(1, nav)
    return H.document(title, body, page, __version__, plotly=plotly)


def _colour_steps():
    """A stepped colour scale: each state code its own colour (plotly interpolates otherwise)."""
    k = len(_STATE_CODE) - 1
    out = []
    for s, code in _STATE_CODE.items():
        lo, hi = max(code - 0.5, 0) / k, min(code + 0.5, k) / k
        out += [[lo, _STATE_COLOUR[s]], [hi, _STATE_COLOUR[s]]]
    return out


def write_html(df, path: str | os.PathLike, **opts) -> None:
    from hevval.core.atomic import write_text
    from hevval.report.html_report import check_path

    check_path(path)
    write_text(path, render_html(df, **opts))


def junit_xml(df) -> str:
    """JUnit XML: one test suite per run, one test case per check and per gate."""
    import xml.etree.ElementTree as ET

    df = latest(df)
    root = ET.Element("testsuites", name="hevval campaign")
    totals = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
    nothing = nothing_validated(df)
    for run, g in df.groupby("run", sort=True):
        suite = ET.SubElement(root, "testsuite", name=_clean(run))
        counts = dict.fromkeys(totals, 0)
        if (g["status"] == "error").any():
            case = ET.SubElement(suite, "testcase", classname=_clean(run), name="read")
            ET.SubElement(case, "error", message=_clean(str(g["reason"].iloc[0])))
            counts["tests"] += 1
            counts["errors"] += 1
        for check, c in g[g["status"] != "error"].groupby("check", sort=False):
            case = ET.SubElement(suite, "testcase", classname=_clean(run), name=_clean(check))
            counts["tests"] += 1
            if (c["status"] == "skipped").all():
                ET.SubElement(case, "skipped", message=_clean(str(c["reason"].iloc[0])))
                counts["skipped"] += 1
            for _, r in c[c["verdict"].notna()].iterrows():
                case = ET.SubElement(suite, "testcase", classname=_clean(run), name=_clean(f"{check}: {r['metric']} gate"))
                counts["tests"] += 1
                bound = _bound_text(r)
                if r["verdict"] == FAIL:
                    ET.SubElement(case, "failure", message=_clean(f"{r['metric']} = {r['value']:.6g}, gate {bound}"))
                    counts["failures"] += 1
                elif r["verdict"] != PASS:
                    ET.SubElement(case, "skipped", message=_clean(f"gate {bound} not evaluated"))
                    counts["skipped"] += 1
        if run in nothing:  # never a green suite when nothing was checked (as hevval validate --junit)
            case = ET.SubElement(suite, "testcase", classname=_clean(run), name="validation.something_validated")
            ET.SubElement(case, "failure", message=_clean(nothing[run]), type="NothingValidated")
            counts["tests"] += 1
            counts["failures"] += 1
        for k, v in counts.items():
            suite.set(k, str(v))
            totals[k] += v
    for k, v in totals.items():
        root.set(k, str(v))
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def _bound_text(r) -> str:
    lo, hi = r["gate_min"], r["gate_max"]
    if math.isfinite(lo) and math.isfinite(hi):
        return f"{lo:g} <= {r['metric']} <= {hi:g}"
    return f"{r['metric']} >= {lo:g}" if math.isfinite(lo) else f"{r['metric']} <= {hi:g}"


def _clean(s: str) -> str:
    """Text safe in XML 1.0: control characters (from a file name, a log) become escapes."""
    return "".join(ch if ch in "\t\n\r" or ord(ch) >= 0x20 and ch not in "\ufffe\uffff" else f"\\x{ord(ch):02x}"
                   for ch in str(s))


def write_junit(df, path: str | os.PathLike) -> None:
    from hevval.core.atomic import write_text

    write_text(path, junit_xml(df))
