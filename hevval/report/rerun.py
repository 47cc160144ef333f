"""A Rerun recording (``.rrd``) of a validation, for interactive inspection: ``rerun report.rrd``.

Entities, all on the timeline ``time`` (a duration in seconds from the start of the run):

* ``checks/<check>/experiment``, ``/simulation``, ``/residual`` -- scalars in the check's SI unit;
  ``checks/<check>/metrics`` -- static markdown of the check's Table-3 metrics and gates, and the
  same numbers as static values (``AnyValues``);
* ``drivability/speed`` [m/s], ``/acceleration`` [m/s^2], ``/jerk`` [m/s^3], their comfort
  limits ``drivability/limits/...``, and a static summary ``drivability/summary``;
* ``states/<channel>`` -- gear and clutch states of the run (``amt.gear``, ``clutch.state``, ...);
* ``report/summary`` -- static markdown: provenance, gate verdict, Table 3;
* ``sections/<section>/<plot>/<series>`` and ``sections/<section>/tables`` for further sections
  (see :mod:`hevval.report.sections`).

Every series is sent as columns (one ``send_columns`` call per entity), never sample by
sample.  The recording carries a default blueprint: a grid with one time-series view per
check (experiment and simulation overlaid, the colours of the HTML report), a tab with
the residuals, one with drivability and states, and the summary beside them.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from hevval.report.sections import EXPERIMENT, RESIDUAL, SIMULATION, compare_sections, is_compare_result, slug
from hevval.validation.result import OK, ValidationResult

TIMELINE = "time"

COLOURS = {EXPERIMENT: (31, 95, 191), SIMULATION: (214, 39, 40), RESIDUAL: (106, 61, 154),
           "limit": (255, 127, 14), "speed": (31, 95, 191), "acceleration": (31, 95, 191), "jerk": (31, 95, 191)}
_CYCLE = ((31, 95, 191), (214, 39, 40), (44, 160, 44), (255, 127, 14), (148, 103, 189), (140, 86, 75))
STATE_CHANNELS = ("amt.gear", "amt.gear_cmd", "amt.state", "clutch.state", "engine.mode", "hcu.mode")

_METRICS = (("n", "n"), ("slope", "slope a"), ("offset", "offset b"), ("bias", "bias"), ("r2", "R²"), ("sdfe", "SDFE"),
            ("rmse", "RMSE"), ("fit_percent", "FIT %"), ("max_abs_error", "max |e|"), ("lag_s", "lag [s]"),
            ("coverage", "coverage"))


def _f(x, digits: int = 4) -> str:
    if x is None:
        return "–"
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return str(int(x))
    return "–" if not math.isfinite(x) else f"{x:.{digits}g}"


def _md_cell(x) -> str:
    return str(x).replace("|", "\\|").replace("\n", " ")


def _row(*cells) -> str:
    """One markdown table row, every cell escaped (a label such as ``max |e|`` holds pipes)."""
    return "| " + " | ".join(_md_cell(c) for c in cells) + " |"


def _bound(g) -> str:
    if g.min is not None and g.max is not None:
        return f"{_f(g.min)} … {_f(g.max)}"
    return f"≥ {_f(g.min)}" if g.min is not None else f"≤ {_f(g.max)}"


def summary_markdown(result: ValidationResult) -> str:
    """Provenance, verdict and the Table-3-like table as markdown."""
    dur = float(result.t[-1]) if result.t.size else 0.0
    lines = [f"# hevval validate: {Path(result.source).name if result.source else ''}", "",
             f"* input file: `{result.source}`", f"* SHA-256: `{result.sha256}`",
             f"* hevval {result.hevval_version}, vehicle `{result.vehicle_name}` (`{result.vehicle_path}`)",
             f"* date (UTC): {result.created}", f"* {result.rate:g} Hz, {dur:.1f} s, {result.t.size} samples",
             f"* gates: `{result.gates_source}`", ""]
    failed = result.failed_gates
    if not result.gates:
        lines.append("**no gates applied**")
    elif failed:
        lines.append(f"**FAIL: {len(failed)} of {len(result.gates)} gates failed**")
        lines += [f"* {g.check}: {g.message}" for g in failed]
    else:
        lines.append(f"**PASS: all {len(result.gates)} gates passed**")
    lines += ["", "## Fit of each subsystem model (as Table 3)", "",
              _row("check", "unit", *(lbl for _, lbl in _METRICS), "gates"),
              "|---|---|" + "---:|" * len(_METRICS) + "---|"]
    for c in result.checks:
        v = result.verdict.checks.get(c.name)  # the verdict as judged, never recomputed here
        verdict = "–" if v is None else ("FAIL " + ", ".join(v.failed)) if v.state == "fail" else (
            "pass" if v.state == "pass" else "–")
        if c.status != OK:
            cells = ["skipped: " + str(c.reason)] + [""] * (len(_METRICS) - 1)
        else:
            cells = [_f(getattr(c.metrics, k)) for k, _ in _METRICS]
        lines.append(_row(c.name, c.unit or "-", *cells, verdict))
    return "\n".join(lines) + "\n"


def check_markdown(result: ValidationResult, c) -> str:
    inputs = ", ".join(c.inputs + tuple(f"{n}(t=0)" for n in c.initial))
    lines = [f"# {c.title} ({c.name})", "", f"`{c.output}` [{c.unit or '-'}] simulated from `{inputs}`, "
             f"eq. {c.equations}.", "", f"A good fit vouches for: {c.verifies}.", ""]
    if c.status != OK:
        return "\n".join(lines + [f"**skipped**: {c.reason}"]) + "\n"
    gates = {g.metric: g for g in result.gates if g.check == c.name}
    lines += ["| metric | value | gate | status |", "|---|---:|---:|---|"]
    for k, lbl in _METRICS:
        g = gates.get(k)
        lines.append(_row(lbl, _f(getattr(c.metrics, k), 6), "" if g is None else _bound(g),
                          "" if g is None else g.status))
    if c.metrics.reason:
        lines += ["", f"note: {c.metrics.reason}"]
    return "\n".join(lines) + "\n"


def drivability_markdown(d) -> str:
    lines = ["# Drivability (as Fig. 17)", "", d.method + ".", "",
             "| signal | min | " + " | ".join(f"p{p}" for p in d.acceleration_stats.percentiles)
             + " | max | limit | time beyond limit |", "|---|" + "---:|" * (len(d.acceleration_stats.percentiles) + 4)]
    for name, unit, s in (("acceleration", "m/s²", d.acceleration_stats), ("jerk", "m/s³", d.jerk_stats)):
        lines.append(f"| {name} [{unit}] | {_f(s.min)} | " + " | ".join(_f(v) for v in s.percentiles.values())
                     + f" | {_f(s.max)} | ±{_f(s.limit)} | {100 * s.share_beyond:.2f} % |")
    n_acc = sum(e.kind == "acceleration" for e in d.events)
    lines += ["", f"{len(d.events)} events beyond the limits ({n_acc} acceleration, {len(d.events) - n_acc} jerk); "
                  f"{sum(e.shift for e in d.events)} during a gear shift, {sum(e.clutch for e in d.events)} during a "
                  "clutch engagement.", ""]
    strongest = sorted(sorted(d.events, key=lambda e: -abs(e.peak) / e.limit)[:20], key=lambda e: e.start)
    if strongest:
        lines += ["| kind | start [s] | end [s] | peak | at [s] | gear shift | clutch |", "|---|---:|---:|---:|---:|---|---|"]
        lines += [f"| {e.kind} | {e.start:.2f} | {e.end:.2f} | {_f(e.peak)} | {e.t_peak:.2f} | "
                  f"{'yes' if e.shift else ''} | {'yes' if e.clutch else ''} |" for e in strongest]
    return "\n".join(lines) + "\n"


def _series(rec, path: str, t: np.ndarray, values, name: str, colour, width: float = 1.5) -> None:
    import rerun as rr

    rec.log(path, rr.SeriesLines(colors=[colour], names=[name], widths=[width]), static=True)
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                     columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))


def _markdown(rec, path: str, text: str) -> None:
    import rerun as rr

    rec.log(path, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)


def _log_result(rec, result: ValidationResult, views: dict) -> None:
    import rerun as rr
    import rerun.blueprint as rrb

    t = np.asarray(result.t, dtype=float)
    _markdown(rec, "report/summary", summary_markdown(result))
    for c in result.checks:
        base = f"checks/{slug(c.name)}"
        _markdown(rec, f"{base}/metrics", check_markdown(result, c))
        if c.status != OK:
            continue
        unit = c.unit if c.unit not in ("", "1") else "-"
        tc = np.asarray(c.t if c.t is not None else result.t, dtype=float)  # the check's own window
        _series(rec, f"{base}/experiment", tc, c.experiment, f"experiment [{unit}]", COLOURS[EXPERIMENT])
        _series(rec, f"{base}/simulation", tc, c.simulation, f"simulation [{unit}]", COLOURS[SIMULATION])
        _series(rec, f"{base}/residual", tc, c.residual, f"residual [{unit}]", COLOURS[RESIDUAL], 1.0)
        m = c.metrics
        rec.log(f"{base}/metrics", rr.AnyValues(**{k: float(getattr(m, k)) for k, _ in _METRICS}, unit=c.unit),
                static=True)
        views["checks"].append(rrb.TimeSeriesView(origin=f"/{base}", name=f"{c.title} [{unit}]",
                                                  contents=[f"/{base}/experiment", f"/{base}/simulation"]))
        views["residuals"].append(rrb.TimeSeriesView(origin=f"/{base}/residual", name=f"{c.name} residual [{unit}]"))
    d = result.extras.get("drivability")
    if d is not None:
        td = np.asarray(d.t, dtype=float)
        _series(rec, "drivability/speed", td, d.speed, "speed, filtered [m/s]", COLOURS["speed"])
        _series(rec, "drivability/acceleration", td, d.acceleration, "acceleration [m/s²]", COLOURS["acceleration"])
        _series(rec, "drivability/jerk", td, d.jerk, "jerk [m/s³]", COLOURS["jerk"], 1.0)
        span = np.array([td[0], td[-1]])
        for kind, lim, unit in (("acceleration", d.acceleration_stats.limit, "m/s²"),
                                ("jerk", d.jerk_stats.limit, "m/s³")):
            for side, sign in (("upper", 1.0), ("lower", -1.0)):
                _series(rec, f"drivability/limits/{kind}_{side}", span, [sign * lim] * 2,
                        f"comfort limit {sign * lim:+g} {unit}", COLOURS["limit"], 1.0)
        _markdown(rec, "drivability/summary", drivability_markdown(d))
        rec.log("drivability/summary", rr.AnyValues(
            cutoff_hz=d.cutoff, order=d.order, rate_hz=d.rate,
            acceleration_share_beyond=d.acceleration_stats.share_beyond,
            jerk_share_beyond=d.jerk_stats.share_beyond, events=len(d.events)), static=True)
        title = f"(order {d.order}, -3 dB at {d.cutoff:g} Hz)"
        views["drivability"] += [
            rrb.TimeSeriesView(origin="/drivability/speed", name="speed, filtered [m/s]"),
            rrb.TimeSeriesView(origin="/drivability", name=f"acceleration [m/s²] {title}",
                               contents=["/drivability/acceleration", "/drivability/limits/acceleration_*"]),
            rrb.TimeSeriesView(origin="/drivability", name=f"jerk [m/s³] {title}",
                               contents=["/drivability/jerk", "/drivability/limits/jerk_*"])]
    states = [n for n in STATE_CHANNELS if n in result.run]
    for i, name in enumerate(states):
        _series(rec, f"states/{name}", t, result.run[name], name, _CYCLE[(i + 2) % len(_CYCLE)])
    if states:
        views["drivability"].append(rrb.TimeSeriesView(origin="/states", name="gear and clutch states [-]"))


def _log_sections(rec, sections, views: dict) -> None:
    import rerun.blueprint as rrb

    for sec in sections:
        sid = slug(sec.key)
        if sec.text or sec.tables:
            parts = [f"# {sec.title}", "", sec.text, ""]
            for tb in sec.tables:
                parts += [f"## {tb.title}", "", "| " + " | ".join(_md_cell(c) for c in tb.columns) + " |",
                          "|" + "---|" * len(tb.columns)]
                parts += ["| " + " | ".join(_md_cell(v if isinstance(v, str) else _f(v)) for v in r) + " |"
                          for r in tb.rows]
                if tb.note:
                    parts += ["", tb.note]
                parts.append("")
            _markdown(rec, f"sections/{sid}/tables", "\n".join(parts))
        for p in sec.plots:
            pid = slug(p.key)
            unit = p.unit if p.unit not in ("", "1") else "-"
            for i, s in enumerate(p.series):
                colour = COLOURS.get(s.role) or _CYCLE[i % len(_CYCLE)]
                _series(rec, f"sections/{sid}/{pid}/{slug(s.name)}", np.asarray(p.t, dtype=float), s.values,
                        f"{s.name} [{unit}]", colour)
            views.setdefault(sec.title, []).append(
                rrb.TimeSeriesView(origin=f"/sections/{sid}/{pid}", name=f"{p.title} [{unit}]"))


def blueprint(views: dict, texts: list[tuple[str, str]]):
    """The default layout: tabs of time-series grids (checks, residuals, drivability, sections)
    beside tabs of the markdown documents (``texts``: entity path, tab name)."""
    import rerun.blueprint as rrb

    tabs = [rrb.Grid(*v, name=name) for name, v in views.items() if v]
    docs = [rrb.TextDocumentView(origin=f"/{p}", name=name) for p, name in texts]
    main = rrb.Tabs(*tabs) if tabs else rrb.Grid()
    side = rrb.Tabs(*docs) if docs else None
    root = rrb.Horizontal(main, side, column_shares=[3, 1]) if side is not None else main
    return rrb.Blueprint(root, collapse_panels=False)


def check_path(path: str | os.PathLike) -> None:
    from hevval.core.errors import HevvalInputError

    if Path(path).suffix.lower() != ".rrd":
        raise HevvalInputError(path, "the Rerun recording must be written as .rrd")
    from hevval.core.errors import require_extra

    require_extra("rerun", "rerun", "a Rerun recording (--rrd)", path)


def write(result: ValidationResult | None, path: str | os.PathLike, sections=(), *,
          recording_name: str | None = None) -> None:
    """Write the recording of ``result`` (and ``sections``) to ``path`` atomically."""
    import rerun as rr

    from hevval.core.atomic import atomic_path

    check_path(path)
    provenance = None
    if is_compare_result(result):  # hevval compare: its tables and overlays as sections
        c_title, provenance, c_sections = compare_sections(result)
        recording_name = recording_name or c_title
        sections = c_sections + list(sections)
        result = None
    views: dict[str, list] = {"checks": [], "residuals": [], "drivability": []}
    texts = []
    if result is not None:
        texts = [("report/summary", "summary")] + [(f"checks/{slug(c.name)}/metrics", c.name) for c in result.checks]
        if result.extras.get("drivability") is not None:
            texts.append(("drivability/summary", "drivability"))
    if provenance:
        texts.append(("report/summary", "summary"))
    texts += [(f"sections/{slug(s.key)}/tables", s.title) for s in sections if s.text or s.tables]
    rec = rr.RecordingStream("hevval", send_properties=True)
    with atomic_path(path) as tmp:
        try:
            rec.save(tmp)
            rec.send_recording_name(recording_name or (
                f"hevval validate {Path(result.source).name}" if result is not None and result.source
                else "hevval report"))
            if result is not None:
                rec.send_property("hevval", rr.AnyValues(
                    input=str(result.source), sha256=str(result.sha256), hevval_version=result.hevval_version,
                    vehicle=result.vehicle_name, created=result.created, passed=result.passed))
                _log_result(rec, result, views)
            if provenance:
                _markdown(rec, "report/summary", "\n".join(
                    [f"# {recording_name}", ""] + [f"* {k}: `{v}`" for k, v in provenance]) + "\n")
            _log_sections(rec, sections, views)
            # the layout depends on what was logged, so it goes last (as the default blueprint)
            rec.send_blueprint(blueprint(views, texts), make_active=True, make_default=True)
            rec.flush()
        finally:
            rec.disconnect()
