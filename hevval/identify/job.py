"""One ``hevval identify`` job: read the runs, identify, write the vehicle
directory, score train and test runs, render the result.  The CLI is a thin
layer over :func:`identify_files`."""

from __future__ import annotations

import html as _html
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from hevval.identify.evaluate import Row, score
from hevval.identify.params import Identified


@dataclass
class Job:
    kind: str
    out: Path
    identified: Identified
    rows: list[Row] = field(default_factory=list)

    def as_dict(self) -> dict:
        i = self.identified
        return {"kind": self.kind, "vehicle_dir": str(self.out), "runs": i.runs, "notes": i.notes,
                "parameters": [e.as_dict() for e in i.estimates],
                "flagged": [e.name for e in i.flagged()], "runs_table": [r.as_dict() for r in self.rows]}


def read_runs(paths, mapping=None, rate: float = 20.0, dbc=None) -> list[tuple[str, object]]:
    """(file name, Run) of each log; ``dbc``: DBC file(s) for raw CAN logs (``--dbc``)."""
    from hevval import ingest
    return [(Path(p).name, ingest.read(p, mapping=mapping, dbc=dbc, rate=rate)) for p in paths]


def identify_files(kind: str, train: list, out, test: list = (), mapping=None, rate: float = 20.0,
                   base=None, force: bool = False, dbc=None, **options) -> Job:
    """Identify ``kind`` ("battery", "roadload", "fuel_meter") from the ``train`` logs, write
    the vehicle directory ``out`` and score the ``train`` and ``test`` logs on it.  ``dbc``:
    DBC file(s) for raw CAN logs, as ``validate --dbc``."""
    from hevval.identify import writer

    writer.check_output(Path(out), force, [base] if base else [])  # before any work
    dbc = list(dbc) if dbc else None
    runs = read_runs(train, mapping, rate, dbc)
    tests = read_runs(test, mapping, rate, dbc) if test else []
    return identify_runs(kind, runs, out, tests, base=base, force=force, **options)


def identify_runs(kind: str, runs: list, out, tests: list = (), base=None, force: bool = False, **options) -> Job:
    """:func:`identify_files` on runs already read: ``runs`` and ``tests`` are (name, Run) pairs."""
    from hevval.identify import writer

    writer.check_output(Path(out), force, [base] if base else [])
    sections, files, ident = _identify(kind, runs, base, **options)
    from hevval.models.params import load_vehicle

    # checked by the loader before it is put in place: a job never leaves a folder hevval refuses
    writer.write_vehicle_dir(Path(out), sections, files, [ident], base=base, force=force,
                             name=f"{kind} identified from {', '.join(n for n, _ in runs)}", verify=load_vehicle)
    rows = score(kind, out, [(n, r, "train") for n, r in runs] + [(n, r, "test") for n, r in tests])
    return Job(kind, Path(out), ident, rows)


def _identify(kind, runs, base, **options):
    if kind == "battery":
        from hevval.identify.battery import BatteryRun, battery_output, fit_battery

        bruns = [BatteryRun.from_run(r, n) for n, r in runs]
        eta = options.pop("coulombic_efficiency", None)
        if eta is None:
            eta = _base_battery(base).coulombic_efficiency if base else 1.0
        fit = fit_battery(bruns, coulombic_efficiency=eta, **options)
        sections, files = battery_output(fit, bruns)
        return sections, files, fit.identified
    if kind == "roadload":
        from hevval.identify.roadload import identify_roadload

        return identify_roadload(runs, base, **options)
    if kind == "fuel_meter":
        from hevval.identify.fuel_meter import identify_fuel_meter

        return identify_fuel_meter(runs, base, **options)
    raise ValueError(kind)


def _base_battery(base):
    from hevval.models.params import load_vehicle

    return load_vehicle(base).battery


# -- rendering -------------------------------------------------------------------------

def _num(v: float, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.5g}" + (f" {unit}" if unit else "")


def text_lines(job: Job) -> list[str]:
    i = job.identified
    lines = [f"identified {job.kind} from {', '.join(i.runs)} -> {job.out}", ""]
    lines.append(f"{'parameter':<22} {'value':>12} {'unit':<5} {'95 % interval':>27}  flags")
    for e in i.estimates:
        flags = []
        if not e.measured:
            flags.append("not measured")
        if e.wide:
            flags.append("WIDE: interval wider than the value")
        lines.append(f"{e.name:<22} {e.value:>12.6g} {e.unit:<5} [{e.lo:>12.6g}, {e.hi:>12.6g}]  {', '.join(flags)}")
    lines += [""] + [f"note: {n}" for n in i.notes]
    if i.flagged():
        lines.append(f"warning: {len(i.flagged())} parameter(s) with an interval wider than the value: "
                     + ", ".join(e.name for e in i.flagged()))
    if job.rows:
        lines += ["", f"{'run':<28} {'role':<5} {'a':>8} {'b':>10} {'R^2':>8} {'SDFE':>10} {'RMSE':>10}"]
        for r in job.rows:
            if r.status != "ok":
                lines.append(f"{r.run:<28} {r.role:<5} skipped: {r.reason}")
                continue
            lines.append(f"{r.run:<28} {r.role:<5} {r.a:>8.4f} {r.b:>10.4g} {r.r2:>8.4f} {r.sdfe:>10.4g} "
                         f"{r.rmse:>10.4g} {r.unit}  ({r.check})")
    return lines


def write_json(job: Job, path) -> None:
    from hevval.core.atomic import write_text

    def clean(o):
        if isinstance(o, float) and not math.isfinite(o):
            return None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, list):
            return [clean(v) for v in o]
        return o

    write_text(path, json.dumps(clean(job.as_dict()), indent=2) + "\n")


def write_html(job: Job, path) -> None:
    from hevval.core.atomic import write_text

    esc = _html.escape
    i = job.identified
    par = "".join(f"<tr><td>{esc(e.name)}</td><td>{e.value:.6g}</td><td>{esc(e.unit)}</td>"
                  f"<td>[{e.lo:.6g}, {e.hi:.6g}]</td><td>{'' if e.measured else 'not measured'}"
                  f"{' WIDE' if e.wide else ''}</td></tr>" for e in i.estimates)
    runs = "".join(f"<tr><td>{esc(r.run)}</td><td>{r.role}</td><td>{_num(r.a)}</td><td>{_num(r.b)}</td>"
                   f"<td>{_num(r.r2)}</td><td>{_num(r.sdfe)}</td><td>{_num(r.rmse, r.unit)}</td>"
                   f"<td>{esc(r.reason)}</td></tr>" for r in job.rows)
    notes = "".join(f"<li>{esc(n)}</li>" for n in i.notes)
    doc = (f"<!doctype html><html><head><meta charset='utf-8'><title>hevval identify {esc(job.kind)}</title>"
           "<style>body{font-family:sans-serif}td,th{padding:2px 8px;border-bottom:1px solid #ddd}</style></head>"
           f"<body><h1>identify {esc(job.kind)}</h1><p>runs: {esc(', '.join(i.runs))}; output {esc(str(job.out))}</p>"
           f"<table><tr><th>parameter</th><th>value</th><th>unit</th><th>95 % interval</th><th>flags</th></tr>{par}"
           f"</table><ul>{notes}</ul><h2>train and test</h2><table><tr><th>run</th><th>role</th><th>a</th>"
           f"<th>b</th><th>R²</th><th>SDFE</th><th>RMSE</th><th></th></tr>{runs}</table></body></html>\n")
    write_text(path, doc)
