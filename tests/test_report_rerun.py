"""Rerun recording: read back with rr.chunk.RrdReader, every series with its samples and values,
static metrics, colours, and a blueprint with one time-series view per check."""

from __future__ import annotations

import numpy as np
import pytest

import report_results
from hevval.report import write_outputs
from hevval.report import rerun as rrep
from hevval.report.sections import Plot, Section, Series, Table
from hevval.validation.result import OK

rr = pytest.importorskip("rerun")


def _read(path):
    """entity path -> {"series": (t [s], values), "static": {component: value}} from the recording store."""
    reader = rr.chunk.RrdReader(str(path))
    out: dict[str, dict] = {}
    for ch in reader.stream():
        rb = ch.to_record_batch()
        ent = out.setdefault(ch.entity_path, {"t": [], "v": [], "static": {}})
        if ch.is_static:
            for f in rb.schema:
                if f.name != "rerun.controls.RowId":
                    v = rb.column(f.name).to_pylist()[0]
                    ent["static"][f.name] = v[0] if isinstance(v, list) and len(v) == 1 else v
        elif "Scalars:scalars" in rb.schema.names:
            ent["t"].append(rb.column(rrep.TIMELINE).cast("int64").to_numpy() / 1e9)
            ent["v"].append(np.concatenate(rb.column("Scalars:scalars").to_pylist()))
    for ent in out.values():
        if ent["t"]:
            order = np.argsort(np.concatenate(ent["t"]), kind="stable")
            ent["t"] = np.concatenate(ent["t"])[order]
            ent["v"] = np.concatenate(ent["v"])[order]
    return reader, out


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    result = report_results.mixed_result()
    path = tmp_path_factory.mktemp("rrd") / "report.rrd"
    sections = [Section("compare", "Control signals", text="sections as hevval compare passes them",
                        tables=(Table("energy", ("quantity", "bench", "sim"), (("fuel [kg]", 1.5, 1.45),)),),
                        plots=(Plot("torque_cmd", "engine torque command", "engine torque", "N m", result.t,
                                    (Series("bench", result.run["engine.torque"], "experiment"),
                                     Series("simulation", 0.5 * result.run["engine.torque"], "simulation"))),))]
    rrep.write(result, path, sections=sections)
    reader, ents = _read(path)
    return result, path, reader, ents


def test_every_check_has_experiment_simulation_and_residual(recording):
    result, _, _, ents = recording
    ran = [c for c in result.checks if c.status == OK]
    assert len(ran) == 5
    for c in ran:
        n = c.t.size  # each check on its own window, on the run's time axis
        for role, values in (("experiment", c.experiment), ("simulation", c.simulation), ("residual", c.residual)):
            ent = ents[f"/checks/{c.name}/{role}"]
            assert ent["v"].size == n, (c.name, role)
            np.testing.assert_array_equal(ent["v"], values)
            np.testing.assert_allclose(ent["t"], c.t, atol=1e-9)
    skipped = [c for c in result.checks if c.status != OK]
    for c in skipped:
        assert f"/checks/{c.name}/experiment" not in ents
        assert c.reason in ents[f"/checks/{c.name}/metrics"]["static"]["TextDocument:text"]


def test_metrics_are_static_text_and_values(recording):
    result, _, _, ents = recording
    c = result.check("amt_torque")
    st = ents["/checks/amt_torque/metrics"]["static"]
    assert st["TextDocument:media_type"] == "text/markdown"
    assert f"{c.metrics.r2:.6g}" in st["TextDocument:text"] and "fail" in st["TextDocument:text"]
    assert st["r2"] == pytest.approx(c.metrics.r2) and st["slope"] == pytest.approx(c.metrics.slope)
    summary = ents["/report/summary"]["static"]["TextDocument:text"]
    assert result.sha256 in summary and "FAIL" in summary and "| amt_torque |" in summary
    props = ents["/__properties/hevval"]["static"]
    assert props["sha256"] == result.sha256 and props["passed"] is False


def test_consistent_colours(recording):
    result, _, _, ents = recording
    colours = {role: {ents[f"/checks/{c.name}/{role}"]["static"]["SeriesLines:colors"]
                      for c in result.checks if c.status == OK} for role in ("experiment", "simulation")}
    assert len(colours["experiment"]) == 1 and len(colours["simulation"]) == 1
    assert colours["experiment"] != colours["simulation"]
    # the same colours as the HTML report
    from hevval.report import html_report as html

    rgba = colours["experiment"].pop()
    assert "#%02x%02x%02x" % (rgba >> 24, (rgba >> 16) & 255, (rgba >> 8) & 255) == html.COLOURS["experiment"]


def test_drivability_states_and_sections(recording):
    result, _, _, ents = recording
    d = result.extras["drivability"]
    for name, values in (("speed", d.speed), ("acceleration", d.acceleration), ("jerk", d.jerk)):
        np.testing.assert_array_equal(ents[f"/drivability/{name}"]["v"], values)
    np.testing.assert_array_equal(ents["/drivability/limits/jerk_upper"]["v"], [1.5, 1.5])
    assert "-3 dB at 4 Hz" in ents["/drivability/summary"]["static"]["TextDocument:text"]
    np.testing.assert_array_equal(ents["/states/amt.gear"]["v"], result.run["amt.gear"])
    np.testing.assert_array_equal(ents["/states/clutch.state"]["v"], result.run["clutch.state"])
    np.testing.assert_array_equal(ents["/sections/compare/torque_cmd/simulation"]["v"],
                                  0.5 * result.run["engine.torque"])
    assert "| fuel [kg] | 1.5 | 1.45 |" in ents["/sections/compare/tables"]["static"]["TextDocument:text"]


def test_blueprint_has_one_time_series_view_per_check(recording):
    result, _, reader, _ = recording
    (bp,) = reader.blueprints()
    views, contents = {}, {}
    for ch in reader.stream(store=bp):
        rb = ch.to_record_batch()
        path = ch.entity_path
        if "ViewBlueprint:class_identifier" in rb.schema.names:
            views[path] = (rb.column("ViewBlueprint:class_identifier").to_pylist()[0][0],
                           rb.column("ViewBlueprint:space_origin").to_pylist()[0][0])
        if "ViewContents:query" in rb.schema.names:
            contents[path.rsplit("/", 1)[0]] = rb.column("ViewContents:query").to_pylist()[0]
    for c in result.checks:
        if c.status != OK:
            continue
        match = [p for p, (kind, origin) in views.items() if kind == "TimeSeries" and origin == f"/checks/{c.name}"]
        assert len(match) == 1, c.name
        assert sorted(contents[match[0]]) == [f"/checks/{c.name}/experiment", f"/checks/{c.name}/simulation"]
    assert any(kind == "TextDocument" and origin == "/report/summary" for kind, origin in views.values())


def test_series_are_sent_as_columns(tmp_path, monkeypatch):
    calls = {"log": 0, "send_columns": 0}
    for name in calls:
        original = getattr(rr.RecordingStream, name)

        def spy(self, *a, _name=name, _orig=original, **kw):
            calls[_name] += 1
            return _orig(self, *a, **kw)

        monkeypatch.setattr(rr.RecordingStream, name, spy)
    result = report_results.sample_result()
    write_outputs(result, rerun=tmp_path / "r.rrd")
    n_series = 3 * sum(c.status == OK for c in result.checks) + 3 + 4 + sum(
        n in result.run for n in rrep.STATE_CHANNELS)
    assert calls["send_columns"] == n_series
    # static styles, documents and properties only, never one call per sample
    assert result.t.size > 20000 and calls["log"] < 200


def test_suffix_is_checked(tmp_path):
    from hevval.core.errors import HevvalInputError

    with pytest.raises(HevvalInputError):
        write_outputs(report_results.sample_result(), rerun=tmp_path / "r.mcap")
    assert list(tmp_path.iterdir()) == []


def test_compare_result_as_sections(tmp_path):
    r = report_results.compare_result()
    path = tmp_path / "compare.rrd"
    write_outputs(r, rerun=path)
    _, ents = _read(path)
    for fit in r.fits:
        np.testing.assert_array_equal(ents[f"/sections/control/{fit.channel}/B_reference"]["v"], fit.b)
        np.testing.assert_array_equal(ents[f"/sections/control/{fit.channel}/A_under_test"]["v"], fit.a)
    tables = ents["/sections/energy/tables"]["static"]["TextDocument:text"]
    assert all(e.description in tables for e in r.energy)
    assert r.sha256_b in ents["/report/summary"]["static"]["TextDocument:text"]


def _tables(markdown_text: str):
    """The tables of a markdown text as a GFM renderer builds them: [(header cells, [row cells])]."""
    from markdown_it import MarkdownIt

    tokens = MarkdownIt("commonmark").enable("table").parse(markdown_text)
    tables, cur, row, cell = [], None, None, None
    for tok in tokens:
        if tok.type == "table_open":
            cur = {"head": None, "rows": []}
        elif tok.type == "tr_open":
            row = []
        elif tok.type in ("th_open", "td_open"):
            cell = ""
        elif tok.type == "inline" and cell is not None:
            cell = tok.content
        elif tok.type in ("th_close", "td_close"):
            row.append(cell)
            cell = None
        elif tok.type == "tr_close":
            if cur["head"] is None:
                cur["head"] = row
            else:
                cur["rows"].append(row)
        elif tok.type == "table_close":
            tables.append((cur["head"], cur["rows"]))
    return tables


def test_every_markdown_table_renders_as_a_table_with_its_columns(recording):
    # the header "max |e|" once broke the Table-3 table into raw text: every table a GFM renderer
    # (Rerun's markdown view is one) reads has all its rows, each with the header's columns
    result, *_ = recording
    texts = [rrep.summary_markdown(result)] + [rrep.check_markdown(result, c) for c in result.checks]
    for text in texts:
        pipe_rows = [ln for ln in text.splitlines() if ln.startswith("|")]
        if not pipe_rows:  # a skipped check: its reason, no table
            continue
        tables = _tables(text)
        assert tables, text
        assert sum(1 + len(rows) for _h, rows in tables) + len(tables) == len(pipe_rows)  # + the --- lines
        for head, rows in tables:
            assert rows and all(len(r) == len(head) for r in rows), (head, rows)
    head, rows = _tables(rrep.summary_markdown(result))[0]
    assert "max |e|" in [h.replace("\\|", "|") for h in head]
    assert [r[0] for r in rows] == [c.name for c in result.checks]
