"""One self-contained HTML report: provenance, gate summary, the Table-3-like
table, per check the paper's Figs. 12-13 (time overlay of experiment and
simulation, scatter of simulation against experiment with the fitted and the
1:1 line) and the residual over time, and the drivability figure (Fig. 17).

Everything is inline: plotly.js once, the styles, and the data as base64
little-endian float32 arrays decoded in the page, each array stored once and
shared by the figures that draw it.  A Content-Security-Policy forbids the page
any network access.  Time overlays keep every sample (SVG lines, zoom and pan;
the residual follows the overlay's time range); scatters are thinned by a
deterministic stride to at most :data:`MAX_SCATTER_POINTS` points.

The report reads only the result (and its run, for gear and clutch states);
quantities are converted from SI for display (km/h, rpm, g/s, %) and the
tables keep the SI values the gates are written in.
"""

from __future__ import annotations

import base64
import html as _html
import json as _json
import math
import os
from pathlib import Path

import numpy as np

from hevval.metrics.gates import FAIL, PASS, SKIP
from hevval.report.sections import (EXPERIMENT, RESIDUAL, SIMULATION, Plot, Section, Table, compare_sections,
                                    is_compare_result, slug)
from hevval.validation.result import OK, ValidationResult
from hevval.core.run import iso_time
from hevval.core.units import from_si, to_si

MAX_SCATTER_POINTS = 5000
#: events of one kind are marked in the drivability figure only when there are at most this many
MAX_EVENT_MARKERS = 500

#: colours shared with the Rerun recording
COLOURS = {EXPERIMENT: "#1f5fbf", SIMULATION: "#d62728", RESIDUAL: "#6a3d9a", "fit": "#2ca02c",
           "identity": "#444444", "limit": "#ff7f0e", "event": "#d62728"}
_CYCLE = ("#1f5fbf", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#17becf", "#7f7f7f")

#: SI unit -> unit shown in figures
DISPLAY_UNIT = {"m/s": "km/h", "rad/s": "rpm", "kg/s": "g/s", "1": "%", "W": "kW", "C": "Ah"}
_UNIT_TEXT = {"m/s^2": "m/s²", "m/s^3": "m/s³", "1": "-", "": "-"}

CSP = ("default-src 'none'; script-src 'unsafe-inline' 'unsafe-eval'; style-src 'unsafe-inline'; "
       "img-src data: blob:; font-src data:; worker-src blob:; connect-src 'none'; form-action 'none'; "
       "base-uri 'none'")
#: the policy of a page whose plotly.js is a file beside it (:func:`shared_plotly`): scripts also from
#: the page's own origin or folder ('self', and file: for a page opened from disk), nothing else
CSP_SHARED = CSP.replace("script-src 'unsafe-inline'", "script-src 'self' file: 'unsafe-inline'")


def display_unit(unit: str) -> str:
    return DISPLAY_UNIT.get(unit, unit)


def to_display(values, unit: str) -> np.ndarray:
    """SI values in the unit shown in figures (unknown units are shown as they are)."""
    shown = display_unit(unit)
    return np.asarray(values, dtype=float) if shown == unit else from_si(values, shown)


def _unit_text(unit: str) -> str:
    return _UNIT_TEXT.get(unit, unit)


def _label(quantity: str, unit: str) -> str:
    return f"{quantity} [{_unit_text(unit)}]"


def _e(x) -> str:
    return _html.escape("" if x is None else str(x), quote=True)


def _f(x, digits: int = 4) -> str:
    if x is None:
        return "–"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        return "–" if not math.isfinite(x) else f"{x:.{digits}g}"
    return str(x)


class _Page:
    """Collects the data arrays (each stored once) and the figure specs of one report."""

    def __init__(self):
        self.data: dict[str, dict] = {}
        self.figures: list[dict] = []

    def array(self, name: str, values, dtype: str = "f4") -> dict:
        if name not in self.data:
            a = np.ascontiguousarray(values, dtype="<" + dtype)
            self.data[name] = {"dtype": dtype, "b64": base64.b64encode(a.tobytes()).decode("ascii"), "n": int(a.size)}
        return {"ref": name}

    def time(self, name: str, t: np.ndarray, trace: dict) -> dict:
        """Put the time axis on ``trace``: x0/dx when uniform, else a stored array."""
        t = np.asarray(t, dtype=float)
        if t.size > 2:
            dt = np.diff(t)
            if np.allclose(dt, dt[0], rtol=1e-9, atol=1e-12):
                trace.update(x0=float(t[0]), dx=float(dt[0]))
                return trace
        trace["x"] = self.array(name, t, "f8")
        return trace

    def figure(self, div: str, data: list, layout: dict, link: str | None = None) -> str:
        self.figures.append({"id": div, "data": data, "layout": layout, **({"link": link} if link else {})})
        return f'<div class="fig" id="{_e(div)}"></div>'


Page = _Page  # for other reporters that build their own pages (the campaign report)


def _layout(title: str, x_title: str, y_title: str, height: int = 340, **extra) -> dict:
    axis = {"showline": True, "mirror": True, "ticks": "outside", "linecolor": "#444", "gridcolor": "#e5e5e5",
            "zeroline": False, "automargin": True}
    lay = {"title": {"text": title, "font": {"size": 14}, "x": 0.01, "xanchor": "left"},
           "height": height, "margin": {"l": 70, "r": 20, "t": 60, "b": 50},
           "font": {"family": "system-ui, -apple-system, Segoe UI, Roboto, sans-serif", "size": 12},
           "paper_bgcolor": "#fff", "plot_bgcolor": "#fff",
           "legend": {"orientation": "h", "x": 1, "xanchor": "right", "y": 1.02, "yanchor": "bottom"},
           "xaxis": {**axis, "title": {"text": x_title}},
           "yaxis": {**axis, "title": {"text": y_title}, "hoverformat": ".5g"},
           "hovermode": "x"}
    lay.update(extra)
    if lay.get("showlegend") is False:
        del lay["legend"]  # an unused legend container would only be ignored by plotly.js
    return lay


def _line(name: str, colour: str, y: dict, width: float = 1.4, dash: str | None = None, step: bool = False,
          **extra) -> dict:
    line = {"color": colour, "width": width}
    if dash:
        line["dash"] = dash
    if step:
        line["shape"] = "hv"
    return {"type": "scatter", "mode": "lines", "name": name, "y": y, "line": line, **extra}


# -- parts of the page ----------------------------------------------------------------

def _header(result: ValidationResult | None, title: str, provenance: list | None) -> str:
    rows = []
    if result is not None:
        dur = float(result.t[-1]) if result.t.size else 0.0
        rows += [("input file", result.source), ("SHA-256", result.sha256),
                 ("hevval version", result.hevval_version),
                 ("vehicle", result.vehicle_name + (f" ({result.vehicle_path})" if result.vehicle_path else "")),
                 ("date (UTC)", result.created),
                 ("start time (t = 0)", iso_time(result.start_time) or "not known"),
                 ("time base", f"{result.rate:g} Hz, {dur:.1f} s, {result.t.size} samples"),
                 ("gates", result.gates_source or "none applied")]
        rows += [(f"initial {v.channel}", f"{v.value:.6g} {v.how}") for v in result.initial]
        # what the reader said about the log: decoding notices and the problems it went on over
        extra = getattr(getattr(result, "run", None), "meta", None)
        extra = getattr(extra, "extra", None) or {}
        native = extra.get("native_rates") or {}
        if native:  # the channels as logged, before the common time base
            rows.append(("channels as logged", "; ".join(
                f"{k}: {v['samples']} samples, {v['rate_hz']:.3g} Hz" for k, v in sorted(native.items()))))
        rows += [("decoding notice", n) for n in extra.get("notices") or []]
        rows += [("reader warning", w) for w in extra.get("warnings") or []]
    rows += list(provenance or [])
    body = "".join(f"<tr><th>{_e(k)}</th><td><code>{_e(v)}</code></td></tr>" for k, v in rows)
    return f'<header><h1>{_e(title)}</h1><table class="prov">{body}</table></header>'


def _gate_summary(result: ValidationResult) -> str:
    gates = result.gates
    nothing = result.verdict.nothing_validated
    if not gates:
        return ('<section id="gates"><h2>Gates</h2><p class="verdict none">no gates applied</p>'
                + (f'<p class="verdict fail">FAIL: {_e(nothing)}</p>' if nothing else "") + "</section>")
    failed = result.verdict.failed_gates
    verdict = (f'<p class="verdict fail">FAIL: {len(failed)} of {len(gates)} gates failed</p>' if failed else
               f'<p class="verdict pass">PASS: all {len(gates)} gates passed</p>' if not nothing else "")
    if nothing:
        verdict += f'<p class="verdict fail">FAIL: {_e(nothing)}</p>'
    rows = []
    for g in gates:
        cls = {FAIL: "fail", PASS: "pass", SKIP: "skip"}.get(g.status, "")
        bound = (f"{_f(g.min)} … {_f(g.max)}" if g.min is not None and g.max is not None else
                 f"≥ {_f(g.min)}" if g.min is not None else f"≤ {_f(g.max)}")
        rows.append(f'<tr class="{cls}"><td><a href="#check-{_e(slug(g.check))}">{_e(g.check)}</a></td>'
                    f"<td>{_e(g.metric)}</td><td>{_e(bound)}</td><td>{_e(_f(g.value, 6))}</td>"
                    f'<td class="status">{_e(g.status)}</td><td class="text">{_e(g.message)}</td></tr>')
    return (f'<section id="gates"><h2>Gates</h2>{verdict}<p class="note">gate file: <code>{_e(result.gates_source)}'
            f"</code>; bounds in the checks' SI units</p>"
            '<table class="data"><thead><tr><th>check</th><th>metric</th><th>bound</th><th>value</th>'
            f'<th>status</th><th>message</th></tr></thead><tbody>{"".join(rows)}</tbody></table></section>')


_METRIC_COLS = (("n", "n"), ("slope", "slope a"), ("offset", "offset b"), ("bias", "bias"), ("r2", "R²"),
                ("sdfe", "SDFE"), ("rmse", "RMSE"), ("fit_percent", "FIT %"), ("max_abs_error", "max |e|"),
                ("lag_s", "lag s"), ("coverage", "coverage"))


def _state_html(result: ValidationResult, name: str) -> str:
    """A check's state as the verdict has it (never recomputed here)."""
    v = result.verdict.checks.get(name)
    if v is None:
        return "–"
    if v.state == "fail":
        return f'<span class="fail">FAIL {_e(", ".join(v.failed))}</span>'
    return '<span class="pass">pass</span>' if v.state == "pass" else "–"


def _bound_text(g) -> str:
    if g is None:
        return ""
    return (f"{_f(g.min)} … {_f(g.max)}" if g.min is not None and g.max is not None else
            f"≥ {_f(g.min)}" if g.min is not None else f"≤ {_f(g.max)}")


def _totals_table(result: ValidationResult) -> str:
    """The cycle totals of the checks that have one, as Table 5."""
    gate_of = {(g.check, g.metric): g for g in result.gates}
    rows = []
    for c in result.checks:
        if c.status != OK:
            continue
        for tot in c.totals:
            g = gate_of.get((c.name, tot.name))
            cls = "" if g is None else {FAIL: "fail", PASS: "pass", SKIP: "skip"}.get(g.status, "")
            rows.append(f'<tr class="{cls}"><td><a href="#check-{_e(slug(c.name))}">{_e(c.name)}</a></td>'
                        f"<td>{_e(tot.quantity)}</td><td>{_e(tot.unit)}</td><td>{_e(_f(tot.measured, 6))}</td>"
                        f"<td>{_e(_f(tot.simulated, 6))}</td><td>{_e(_f(tot.error_percent, 3))}</td>"
                        f'<td>{_e(_bound_text(g))}</td><td class="status">{_e("" if g is None else g.status)}</td></tr>')
    if not rows:
        return ""
    return ('<section id="totals"><h2>Cycle totals (as Table 5)</h2><p class="note">integrals over the samples '
            "each check scored; error = (simulated − measured) / measured in %, its gate in %</p>"
            '<table class="data"><thead><tr><th>check</th><th>total</th><th>unit</th><th>measured</th>'
            "<th>simulated</th><th>error %</th><th>gate %</th><th>status</th></tr></thead>"
            f'<tbody>{"".join(rows)}</tbody></table></section>')


def _checks_table(result: ValidationResult) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in ("check", "unit", *(c[1] for c in _METRIC_COLS), "gates"))
    rows = []
    for c in result.checks:
        verdict = _state_html(result, c.name)
        link = f'<a href="#check-{_e(slug(c.name))}">{_e(c.name)}</a>'
        if c.status != OK:
            cells = f'<td colspan="{len(_METRIC_COLS)}" class="skip">skipped: {_e(c.reason)}</td>'
        else:
            cells = "".join(f"<td>{_e(_f(getattr(c.metrics, k)))}</td>" for k, _ in _METRIC_COLS)
        rows.append(f"<tr><td>{link}</td><td>{_e(_unit_text(c.unit))}</td>{cells}<td>{verdict}</td></tr>")
    skipped = [c for c in result.checks if c.status != OK]
    skipped_html = ("" if not skipped else "<h3>Skipped checks</h3><ul>" + "".join(
        f"<li><b>{_e(c.name)}</b>: {_e(c.reason)}</li>" for c in skipped) + "</ul>")
    return ('<section id="table3"><h2>Fit of each subsystem model (as Table 3)</h2>'
            "<p class=\"note\">X experiment, Y simulation; least-squares line Y = a X + b; R² and SDFE of that "
            "line; RMSE and max |e| of Y − X; FIT = 100 (1 − ‖Y − X‖ / ‖X − mean X‖); lag of the "
            "cross-correlation peak; bias = mean(Y − X). n counts the samples scored: the logged instants of an "
            "output logged sparser than the grid. Units: the check's SI unit.</p>"
            f'<table class="data"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody></table>'
            f"{skipped_html}</section>")


def _check_section(page: _Page, result: ValidationResult, c) -> str:
    sid = slug(c.name)
    inputs = ", ".join(c.inputs + tuple(f"{n}(t=0)" for n in c.initial))
    desc = (f'<p class="note"><code>{_e(c.output)}</code> simulated from <code>{_e(inputs)}</code>, '
            f"eq. {_e(c.equations)}; a good fit vouches for: {_e(c.verifies)}</p>")
    if c.status != OK:
        return (f'<section class="check skipped" id="check-{_e(sid)}"><h2>{_e(c.title)} '
                f'<small>({_e(c.name)})</small></h2>{desc}<p class="skip">skipped: {_e(c.reason)}</p></section>')
    m = c.metrics
    unit, shown = c.unit, display_unit(c.unit)
    exp = to_display(c.experiment, unit)
    sim = to_display(c.simulation, unit)
    res = to_display(c.residual, unit)
    e_ref = page.array(f"c/{sid}/experiment", exp)
    s_ref = page.array(f"c/{sid}/simulation", sim)
    r_ref = page.array(f"c/{sid}/residual", res)
    qty = c.title
    ov, rs, sc = f"fig-{sid}-overlay", f"fig-{sid}-residual", f"fig-{sid}-scatter"
    tc = c.t if c.t is not None else result.t  # the check's own window on the run's time axis
    traces = [page.time(f"c/{sid}/t", tc, _line("experiment", COLOURS[EXPERIMENT], e_ref)),
              page.time(f"c/{sid}/t", tc, _line("simulation", COLOURS[SIMULATION], s_ref, dash="dot"))]
    if c.points is not None:  # an output logged sparser than the grid: the instants it was scored at
        tp, xp, _ = c.points
        keep = np.isfinite(xp)
        traces.append({"type": "scatter", "mode": "markers", "name": f"logged samples scored ({int(keep.sum())})",
                       "x": page.array(f"c/{sid}/points_t", tp[keep], "f8"),
                       "y": page.array(f"c/{sid}/points_x", to_display(xp[keep], unit)),
                       "marker": {"size": 5, "color": COLOURS[EXPERIMENT]}})
    overlay = page.figure(ov, traces, _layout(f"{qty}: experiment and simulation over time", "time [s]", _label(qty.lower(), shown)), link=rs)
    residual = page.figure(rs, [
        page.time(f"c/{sid}/t", tc, _line("residual (simulation − experiment)", COLOURS[RESIDUAL], r_ref, width=1.0)),
    ], _layout(f"{qty}: residual (simulation − experiment) over time", "time [s]", _label("residual", shown),
               height=240,
               showlegend=False), link=ov)

    # scatter of simulation against experiment, thinned by a fixed stride
    stride = max(1, math.ceil(exp.size / MAX_SCATTER_POINTS))
    ok = np.isfinite(exp) & np.isfinite(sim)
    lo = float(min(exp[ok].min(), sim[ok].min())) if ok.any() else 0.0
    hi = float(max(exp[ok].max(), sim[ok].max())) if ok.any() else 1.0
    pad = 0.03 * (hi - lo or 1.0)
    lo, hi = lo - pad, hi + pad
    traces = [{"type": "scatter", "mode": "markers", "name": f"samples (every {stride}th of {exp.size})" if stride > 1 else "samples",
               "x": {"ref": e_ref["ref"], "stride": stride}, "y": {"ref": s_ref["ref"], "stride": stride},
               "marker": {"size": 3, "color": COLOURS[EXPERIMENT], "opacity": 0.35}},
              {"type": "scatter", "mode": "lines", "name": "1:1", "x": [lo, hi], "y": [lo, hi],
               "line": {"color": COLOURS["identity"], "dash": "dash", "width": 1.2}}]
    if math.isfinite(m.slope) and math.isfinite(m.offset):
        # the fitted line, drawn from the result's slope and offset (SI), in display units
        x_si = np.array([lo, hi]) if shown == unit else to_si([lo, hi], shown, unit)
        y_fit = to_display(m.slope * x_si + m.offset, unit)
        traces.append({"type": "scatter", "mode": "lines",
                       "name": f"fit Y = {_f(m.slope)} X {'+' if m.offset >= 0 else '−'} {_f(abs(m.offset))}"
                               f" (R² = {_f(m.r2)})",
                       "x": [lo, hi], "y": [float(v) for v in y_fit], "line": {"color": COLOURS["fit"], "width": 2}})
    sc_layout = _layout(f"{qty}: simulation against experiment", _label("experiment", shown),
                        _label("simulation", shown), height=600, hovermode="closest",
                        legend={"orientation": "h", "x": 0, "y": -0.18, "yanchor": "top"})
    sc_layout["xaxis"]["range"] = [lo, hi]
    sc_layout["yaxis"].update(range=[lo, hi], scaleanchor="x", scaleratio=1)
    sc_layout["margin"]["b"] = 110
    scatter = page.figure(sc, traces, sc_layout)

    gates = [g for g in result.gates if g.check == c.name]
    gate_of = {g.metric: g for g in gates}
    rows = []
    for k, label in _METRIC_COLS:
        g = gate_of.get(k)
        cls = "" if g is None else {FAIL: "fail", PASS: "pass", SKIP: "skip"}.get(g.status, "")
        bound = "" if g is None else (
            f"{_f(g.min)} … {_f(g.max)}" if g.min is not None and g.max is not None else
            f"≥ {_f(g.min)}" if g.min is not None else f"≤ {_f(g.max)}")
        rows.append(f'<tr class="{cls}"><th>{_e(label)}</th><td>{_e(_f(getattr(m, k), 6))}</td>'
                    f'<td>{_e(bound)}</td><td class="status">{_e("" if g is None else g.status)}</td></tr>')
    for tot in c.totals:
        g = gate_of.get(tot.name)
        cls = "" if g is None else {FAIL: "fail", PASS: "pass", SKIP: "skip"}.get(g.status, "")
        rows.append(f'<tr class="{cls}"><th>{_e(tot.quantity)} [%]</th><td>{_e(_f(tot.error_percent, 6))}</td>'
                    f'<td>{_e(_bound_text(g))}</td><td class="status">{_e("" if g is None else g.status)}</td></tr>')
    notes = [m.reason] if m.reason else []
    s_ = c.sampling
    if s_ is not None:
        notes.append(f"{c.output} logged at {_f(s_.output_hz, 3)} Hz ({s_.output_samples} samples in the window "
                     f"{_f(float(tc[0]), 6)} … {_f(float(tc[-1]), 6)} s), grid {s_.grid_hz:g} Hz: upsampling "
                     f"×{_f(s_.upsampling, 3)}; scored at "
                     + ("the logged instants" if s_.at_measured_instants else "the grid samples"))
    notes += [f"{k} samples not scored ({why})" for why, k in c.excluded.items()]
    notes += [f"model failure: no value at {k} samples where the model is declared defined, t = {_f(a, 6)} … "
              f"{_f(b, 6)} s" for a, b, k in c.model_failures]
    notes += list(c.notes)
    note = "".join(f'<p class="note">{_e(x)}</p>' for x in notes)
    unit_note = f"; figures in {_unit_text(shown)}" if shown != unit else ""
    table = (f'<table class="data metrics"><caption>metrics (SI: {_e(_unit_text(unit))}{_e(unit_note)})</caption>'
             "<thead><tr><th>metric</th><th>value</th><th>gate</th><th>status</th></tr></thead>"
             f'<tbody>{"".join(rows)}</tbody></table>{note}')
    return (f'<section class="check" id="check-{_e(sid)}"><h2>{_e(c.title)} <small>({_e(c.name)})</small></h2>'
            f'{desc}<div class="figs"><div class="overlay">{overlay}</div><div class="residual">{residual}</div>'
            f'<div class="scatter">{scatter}</div><div class="metrics">{table}</div></div></section>')


def _drivability_section(page: _Page, result: ValidationResult, d) -> str:
    t = d.t
    v_ref = page.array("d/speed", to_display(d.speed, "m/s"))
    a_ref = page.array("d/acceleration", d.acceleration)
    j_ref = page.array("d/jerk", d.jerk)
    span = [float(t[0]), float(t[-1])]
    data = [
        page.time("d/t", t, _line("speed (filtered)", COLOURS[EXPERIMENT], v_ref, yaxis="y")),
        page.time("d/t", t, _line("acceleration", COLOURS[EXPERIMENT], a_ref, yaxis="y2")),
        page.time("d/t", t, _line("jerk", COLOURS[EXPERIMENT], j_ref, width=1.0, yaxis="y3")),
    ]
    for axis, lim, unit in (("y2", d.acceleration_stats.limit, "m/s²"), ("y3", d.jerk_stats.limit, "m/s³")):
        for sign in (1, -1):
            data.append({"type": "scatter", "mode": "lines", "x": span, "y": [sign * lim] * 2, "yaxis": axis,
                         "name": f"comfort limit ±{lim:g} {unit}", "legendgroup": f"limit{axis}",
                         "showlegend": sign == 1, "line": {"color": COLOURS["limit"], "dash": "dash", "width": 1.2},
                         "hoverinfo": "skip"})
    for kind, axis, symbol in (("acceleration", "y2", "x"), ("jerk", "y3", "circle-open")):
        ev = [e for e in d.events if e.kind == kind]
        if 0 < len(ev) <= MAX_EVENT_MARKERS:
            data.append({"type": "scatter", "mode": "markers", "yaxis": axis, "name": f"{kind} events ({len(ev)})",
                         "x": [e.t_peak for e in ev], "y": [e.peak for e in ev],
                         "marker": {"symbol": symbol, "size": 6, "color": COLOURS["event"]}})
    run = result.run
    states = [(n, lbl) for n, lbl in (("amt.gear", "gear"), ("amt.gear_cmd", "gear command"),
                                      ("clutch.state", "clutch state (0 open, 1 slip, 2 lock)"),
                                      ("amt.state", "AMT state")) if n in run]
    for i, (name, lbl) in enumerate(states):
        ref = page.array(f"s/{slug(name)}", run[name], "i1")
        data.append(page.time("t", result.t, _line(lbl, _CYCLE[(i + 2) % len(_CYCLE)], ref, width=1.2,
                                                   yaxis="y4", step=True)))
    rows = 4 if states else 3
    height = 210 * rows + 120
    lay = _layout(f"Drivability (as Fig. 17): order {d.order}, -3 dB at {d.cutoff:g} Hz", "time [s]",
                  "speed [km/h]", height=height)
    gap, top = 0.04, 1.0
    h = (1.0 - gap * (rows - 1)) / rows
    names = ["yaxis", "yaxis2", "yaxis3", "yaxis4"][:rows]
    # rows from the top: speed, acceleration, jerk, states; one shared time axis at the bottom
    titles = ["speed [km/h]", "acceleration [m/s²]", "jerk [m/s³]", "gear, state [-]"]
    base = dict(lay["yaxis"])
    for k, (name, ttl) in enumerate(zip(names, titles)):
        lay[name] = {**base, "title": {"text": ttl}, "domain": [max(0.0, top - h), top]}
        top -= h + gap
    lay["xaxis"]["anchor"] = "y" + ("" if rows == 1 else str(rows))
    for name in names[1:]:
        lay[name]["anchor"] = "x"
    lay["hovermode"] = "x unified"
    lay["legend"] = {"orientation": "h", "x": 0, "y": -0.06, "yanchor": "top"}
    lay["margin"]["b"] = 120
    fig = page.figure("fig-drivability", data, lay)

    def stats_row(name, unit, s):
        cells = [s.min, *s.percentiles.values(), s.max]
        return (f"<tr><th>{_e(name)} [{_e(unit)}]</th>" + "".join(f"<td>{_e(_f(v))}</td>" for v in cells)
                + f"<td>±{_e(_f(s.limit))}</td><td>{100 * s.share_beyond:.2f} %</td></tr>")

    pct_head = "".join(f"<th>p{p}</th>" for p in d.acceleration_stats.percentiles)
    stats = ('<table class="data"><thead><tr><th>signal</th><th>min</th>' + pct_head +
             "<th>max</th><th>limit</th><th>time beyond limit</th></tr></thead><tbody>"
             + stats_row("acceleration", "m/s²", d.acceleration_stats) + stats_row("jerk", "m/s³", d.jerk_stats)
             + "</tbody></table>")
    n_acc = sum(e.kind == "acceleration" for e in d.events)
    strongest = sorted(sorted(d.events, key=lambda e: -abs(e.peak) / e.limit)[:20], key=lambda e: e.start)
    ev_rows = "".join(
        f"<tr><td>{_e(e.kind)}</td><td>{e.start:.2f}</td><td>{e.end:.2f}</td><td>{_e(_f(e.peak))}</td>"
        f"<td>{e.t_peak:.2f}</td><td>{'yes' if e.shift else ''}</td><td>{'yes' if e.clutch else ''}</td></tr>"
        for e in strongest)
    events = (f"<p>{len(d.events)} events beyond the limits ({n_acc} acceleration, {len(d.events) - n_acc} jerk); "
              f"{sum(e.shift for e in d.events)} during a gear shift, {sum(e.clutch for e in d.events)} during a "
              f"clutch engagement.</p>")
    if strongest:
        events += (f'<table class="data"><caption>the {len(strongest)} strongest events (peak / limit)</caption>'
                   "<thead><tr><th>kind</th><th>start [s]</th><th>end [s]</th><th>peak</th><th>at [s]</th>"
                   f"<th>gear shift</th><th>clutch</th></tr></thead><tbody>{ev_rows}</tbody></table>")
    return (f'<section id="drivability"><h2>Drivability</h2><p class="note">{_e(d.method)}; '
            f"acceleration in m/s², jerk in m/s³.</p>{stats}{fig}{events}</section>")


def _table_html(tb: Table) -> str:
    head = "".join(f"<th>{_e(c)}</th>" for c in tb.columns)
    rows = "".join("<tr>" + "".join(f"<td>{_e(_f(v))}</td>" for v in r) + "</tr>" for r in tb.rows)
    note = f'<p class="note">{_e(tb.note)}</p>' if tb.note else ""
    return (f'<table class="data"><caption>{_e(tb.title)}</caption><thead><tr>{head}</tr></thead>'
            f"<tbody>{rows}</tbody></table>{note}")


def _plot_html(page: _Page, sec: Section, p: Plot) -> str:
    sid, pid = slug(sec.key), slug(p.key)
    shown = p.unit if p.step else display_unit(p.unit)
    data = []
    for i, s in enumerate(p.series):
        colour = COLOURS.get(s.role) or _CYCLE[i % len(_CYCLE)]
        vals = np.asarray(s.values, dtype=float) if p.step else to_display(s.values, p.unit)
        ref = page.array(f"x/{sid}/{pid}/{slug(s.name)}", vals)
        tr = _line(s.name, colour, ref, dash="dot" if s.role == SIMULATION else None, step=p.step)
        data.append(page.time(f"x/{sid}/{pid}/t", p.t, tr))
    return page.figure(f"fig-{sid}-{pid}", data, _layout(p.title, "time [s]", _label(p.quantity, shown)))


def _extra_section(page: _Page, sec: Section) -> str:
    parts = [f'<section class="extra" id="section-{_e(slug(sec.key))}"><h2>{_e(sec.title)}</h2>']
    if sec.text:
        parts.append(f"<p>{_e(sec.text)}</p>")
    parts += [_table_html(tb) for tb in sec.tables]
    parts += [_plot_html(page, sec, p) for p in sec.plots]
    parts.append("</section>")
    return "".join(parts)


_STYLE = """
:root { color-scheme: light; }
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0 auto; max-width: 1500px;
       padding: 0 24px 48px; color: #222; background: #fff; }
h1 { font-size: 1.6em; margin: 20px 0 8px; } h2 { font-size: 1.25em; margin-top: 32px; border-bottom: 1px solid #ccc; }
h2 small { color: #777; font-weight: normal; }
table { border-collapse: collapse; margin: 8px 0; }
table.prov th { text-align: left; padding: 2px 12px 2px 0; color: #555; font-weight: 600; }
table.data th, table.data td { border: 1px solid #ccc; padding: 3px 8px; text-align: right; font-variant-numeric: tabular-nums; }
table.data th:first-child, table.data td:first-child, table.data td.text { text-align: left; }
table.data thead th { background: #f2f2f2; } caption { text-align: left; font-weight: 600; padding: 4px 0; }
tr.fail td, tr.fail th, .fail { color: #b00020; } tr.fail { background: #fdecee; }
tr.pass .status, .pass { color: #116611; } .skip, tr.skip { color: #8a6d00; }
.verdict { display: inline-block; padding: 6px 14px; border-radius: 4px; font-weight: 700; font-size: 1.1em; }
.verdict.pass { background: #e3f4e3; } .verdict.fail { background: #fdecee; } .verdict.none { background: #eee; }
.note { color: #555; font-size: 0.92em; }
nav a { margin-right: 14px; }
.figs { display: grid; grid-template-columns: minmax(0, 2fr) minmax(0, 1fr); gap: 8px 18px; align-items: start; }
.figs .overlay { grid-column: 1; grid-row: 1; } .figs .residual { grid-column: 1; grid-row: 2; }
.figs .scatter { grid-column: 2; grid-row: 1 / span 3; } .figs .metrics { grid-column: 1; grid-row: 3; }
.fig { width: 100%; min-height: 200px; }
footer { margin-top: 40px; color: #777; font-size: 0.9em; }
"""

_SCRIPT = """
(function () {
  "use strict";
  var state = window.hevval = {errors: [], rendered: 0, total: 0, ready: false};
  window.addEventListener("error", function (e) { state.errors.push(String(e.message || e)); });
  var raw = JSON.parse(document.getElementById("hevval-data").textContent);
  var figs = JSON.parse(document.getElementById("hevval-figures").textContent);
  state.total = figs.length;
  var TYPES = {f4: Float32Array, f8: Float64Array, i1: Int8Array};
  var cache = {};
  function decode(name) {
    if (!(name in cache)) {
      var d = raw[name], s = atob(d.b64), b = new Uint8Array(s.length);
      for (var i = 0; i < s.length; i++) b[i] = s.charCodeAt(i);
      cache[name] = new TYPES[d.dtype](b.buffer);
    }
    return cache[name];
  }
  function resolve(v) {
    if (!v || typeof v !== "object" || v.ref === undefined) return v;
    var a = decode(v.ref), k = v.stride || 1;
    if (k === 1) return a;
    var out = new a.constructor(Math.ceil(a.length / k));
    for (var i = 0, j = 0; i < a.length; i += k, j++) out[j] = a[i];
    return out;
  }
  var config = {responsive: true, displaylogo: false, showLink: false, showSendToCloud: false,
                showEditInChartStudio: false, toImageButtonOptions: {format: "svg"}};
  var byId = {};
  var jobs = figs.map(function (f) {
    f.data.forEach(function (tr) {
      if (tr.x !== undefined) tr.x = resolve(tr.x);
      if (tr.y !== undefined) tr.y = resolve(tr.y);
    });
    var el = document.getElementById(f.id);
    byId[f.id] = el;
    return Plotly.newPlot(el, f.data, f.layout, config).then(function () { state.rendered++; });
  });
  Promise.all(jobs).then(function () {
    // the residual follows the overlay's time range and back
    var busy = false;
    figs.forEach(function (f) {
      if (!f.link) return;
      var other = byId[f.link];
      byId[f.id].on("plotly_relayout", function (ev) {
        if (busy || !other) return;
        var upd = null;
        if ("xaxis.range[0]" in ev) upd = {"xaxis.range": [ev["xaxis.range[0]"], ev["xaxis.range[1]"]]};
        else if (ev["xaxis.autorange"]) upd = {"xaxis.autorange": true};
        if (!upd) return;
        busy = true;
        Plotly.relayout(other, upd).then(function () { busy = false; }, function () { busy = false; });
      });
    });
    state.ready = true;
  }, function (e) { state.errors.push(String(e)); console.error(e); });
})();
"""


def _json_script(id_: str, obj) -> str:
    text = _json.dumps(obj, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    return f'<script type="application/json" id="{id_}">{text}</script>'


def _plotly_js() -> str:
    from plotly.offline import get_plotlyjs

    return get_plotlyjs().replace("</script", "<\\/script")


def plotly_file_name() -> str:
    """The name of the shared plotly.js file: its version in it, so reports of another hevval (or
    plotly) in the same folder keep the one they were written with."""
    from plotly.offline import get_plotlyjs_version

    return f"plotly-{get_plotlyjs_version()}.min.js"


def shared_plotly(folder: str | os.PathLike) -> str:
    """Write plotly.js once into ``folder`` (if it is not there with these bytes already) for the
    reports written into that folder; returns the name they load it by (:func:`write` ``plotly=``).

    A folder of N reports then holds one copy of plotly.js (about 4.6 MB) instead of N."""
    from plotly.offline import get_plotlyjs

    from hevval.core.atomic import write_text

    name = plotly_file_name()
    target = Path(folder) / name
    text = get_plotlyjs()
    if not (target.is_file() and target.read_text(encoding="utf-8", errors="replace") == text):
        write_text(target, text)
    return name


def render(result: ValidationResult | None, sections: tuple[Section, ...] | list = (), *,
           title: str | None = None, provenance: list[tuple[str, str]] | None = None,
           plotly: str | None = None) -> str:
    """The report as one HTML string.

    ``sections`` are further parts (tables and time-series plots, e.g. the
    energy table and control-signal overlays of ``hevval compare``), drawn
    after the checks and the drivability figure; ``provenance`` adds
    ``(label, value)`` rows to the header.  ``result`` may be None for a
    report made of sections only, or a comparison (``hevval compare``), whose
    energy table and control-signal overlays become sections.  ``plotly``: None
    to inline plotly.js (one self-contained file), or the name of the shared
    file beside the page (:func:`shared_plotly`).
    """
    if is_compare_result(result):
        c_title, c_prov, c_sections = compare_sections(result)
        title = title or c_title
        provenance = c_prov + list(provenance or [])
        sections = c_sections + list(sections)
        result = None
    from hevval import __version__ as hevval_version
    page = _Page()
    if title is None:
        name = Path(result.source).name if result is not None and result.source else ""
        title = f"hevval validate: {name}" if name else "hevval report"
    body, nav = [], []
    body.append(_header(result, title, provenance))
    if result is not None:
        body.append(_gate_summary(result))
        body.append(_checks_table(result))
        body.append(_totals_table(result))
        nav += [("gates", "gates"), ("table3", "table")]
        for c in result.checks:
            body.append(_check_section(page, result, c))
            nav.append((f"check-{slug(c.name)}", c.name))
        d = result.extras.get("drivability")
        if d is not None:
            body.append(_drivability_section(page, result, d))
            nav.append(("drivability", "drivability"))
    for sec in sections:
        body.append(_extra_section(page, sec))
        nav.append((f"section-{slug(sec.key)}", sec.title))
    nav_html = "<nav>" + "".join(f'<a href="#{_e(i)}">{_e(t)}</a>' for i, t in nav) + "</nav>"
    version = result.hevval_version if result is not None else hevval_version
    body.insert(1, nav_html)
    return document(title, body, page, version, plotly=plotly)


def document(title: str, body: list[str], page: "_Page", version: str, plotly: str | None = None) -> str:
    """The page around ``body`` (HTML parts): styles, the figures of ``page`` and plotly.js, inline
    or (``plotly``: a file name, see :func:`shared_plotly`) loaded from the file beside the page."""
    if plotly is None:
        script, csp, note = f"<script>{_plotly_js()}</script>", CSP, "self-contained, works offline"
    else:
        script = f'<script src="{_e(plotly)}"></script>'
        csp, note = CSP_SHARED, f"works offline with {_e(plotly)} beside it"
    return "".join([
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">",
        f'<meta http-equiv="Content-Security-Policy" content="{csp}">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_e(title)}</title><style>{_STYLE}</style></head><body>",
        "<noscript><p>The figures need JavaScript (inline, nothing is fetched); the tables are readable without."
        "</p></noscript>",
        *body,
        f"<footer>made by hevval {_e(version)}; {note}.</footer>",
        _json_script("hevval-data", page.data),
        _json_script("hevval-figures", page.figures),
        script,
        f"<script>{_SCRIPT}</script>",
        "</body></html>\n",
    ])


def check_path(path: str | os.PathLike) -> None:
    from hevval.core.errors import HevvalInputError

    if Path(path).suffix.lower() not in (".html", ".htm"):
        raise HevvalInputError(path, "the HTML report must be written as .html")


def write(result: ValidationResult | None, path: str | os.PathLike, sections=(), **opts) -> None:
    """Write :func:`render` to ``path`` atomically."""
    from hevval.core.atomic import write_text

    check_path(path)
    write_text(path, render(result, sections, **opts))
