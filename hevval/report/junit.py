"""JUnit XML (the Ant format CI systems read): one test case per check and per gate.

* ``<check>.ran`` -- passes when the check ran, *skipped* (with the reason) when
  its channels were missing;
* ``<check>.<metric>`` -- one per gate: passes, fails with a ``GateFailure``
  whose message is the metric, its bound and the value
  (``r2 = 0.51, gate r2 >= 0.6``), or is skipped when a skipped check's gate
  is ignored (``on_skipped = "ignore"``).

A gate of a skipped check that counts as failed (the default) is a failure.
The suite carries the provenance as ``<properties>``.  The file does not
change the exit code of ``hevval validate``; that stays 0 pass, 1 gate
failed, 2 bad input.
"""

from __future__ import annotations

import math
import os
import re
import socket
import xml.etree.ElementTree as ET

from hevval.metrics.gates import FAIL, SKIP
from hevval.validation.result import OK, ValidationResult
from hevval.core.run import iso_time


def _num(x) -> str:
    return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.6g}"


def _metrics_text(c) -> str:
    m = c.metrics
    unit = "" if c.unit in ("", "1") else f" {c.unit}"
    text = (f"{c.title}: {c.output} from {', '.join(c.inputs + tuple(f'{n}(t=0)' for n in c.initial))}, "
            f"eq. {c.equations}\n"
            f"n = {m.n}, slope a = {_num(m.slope)}, offset b = {_num(m.offset)}{unit}, bias = {_num(m.bias)}{unit}, "
            f"R2 = {_num(m.r2)}, SDFE = {_num(m.sdfe)}{unit}, RMSE = {_num(m.rmse)}{unit}, FIT = {_num(m.fit_percent)} %, "
            f"max |error| = {_num(m.max_abs_error)}{unit}, lag = {_num(m.lag_s)} s, coverage = {_num(m.coverage)}")
    s = c.sampling
    if s is not None:
        text += (f"\n{c.output} logged at {_num(s.output_hz)} Hz ({s.output_samples} samples), grid {s.grid_hz:g} Hz: "
                 f"upsampling x{_num(s.upsampling)}; scored at "
                 + ("the logged instants" if s.at_measured_instants else "the grid samples"))
    for tot in c.totals:
        text += (f"\ntotal {tot.quantity}: measured {_num(tot.measured)} {tot.unit}, simulated {_num(tot.simulated)} "
                 f"{tot.unit}, error {_num(tot.error_percent)} %")
    for why, k in c.excluded.items():
        text += f"\nnot scored: {k} samples ({why})"
    for a, b, k in c.model_failures:
        text += f"\nmodel failure: no value at {k} samples, t = {a:.6g}..{b:.6g} s"
    return text + (f"\nnote: {m.reason}" if m.reason else "")


def to_element(result: ValidationResult) -> ET.Element:
    suite_name = f"hevval validate {result.source}" if result.source else "hevval validate"
    root = ET.Element("testsuites", name="hevval")
    suite = ET.SubElement(root, "testsuite", name=suite_name, timestamp=result.created,
                          hostname=socket.gethostname() or "localhost")
    props = ET.SubElement(suite, "properties")
    for name, value in (("input", result.source), ("sha256", result.sha256), ("start_time", iso_time(result.start_time)),
                        ("hevval_version", result.hevval_version),
                        ("vehicle", result.vehicle_name), ("vehicle_path", result.vehicle_path),
                        ("gates", result.gates_source), ("rate_hz", f"{result.rate:g}"),
                        ("duration_s", f"{float(result.t[-1]) if result.t.size else 0.0:g}")):
        if value is not None:
            ET.SubElement(props, "property", name=name, value=str(value))

    counts = {"tests": 0, "failures": 0, "skipped": 0}
    elapsed_total = 0.0

    def case(check: str, name: str, elapsed=None) -> ET.Element:
        nonlocal elapsed_total
        attrs = {"classname": f"hevval.{check}", "name": name}
        if elapsed is not None:  # only when the result knows how long the check took
            attrs["time"] = f"{elapsed:.3f}"
            elapsed_total += elapsed
        counts["tests"] += 1
        return ET.SubElement(suite, "testcase", attrs)

    by_check: dict[str, list] = {}
    for g in result.gates:
        by_check.setdefault(g.check, []).append(g)
    names = [c.name for c in result.checks] + [n for n in by_check if n not in {c.name for c in result.checks}]
    checks = {c.name: c for c in result.checks}
    for name in names:
        c = checks.get(name)
        if c is not None:
            tc = case(name, f"{name}.ran", getattr(c, "elapsed_s", None))
            if c.status != OK:
                ET.SubElement(tc, "skipped", message=c.reason or "skipped")
                counts["skipped"] += 1
            else:
                ET.SubElement(tc, "system-out").text = _metrics_text(c)
        for g in by_check.get(name, []):
            tc = case(name, f"{name}.{g.metric}")
            if g.status == FAIL:
                f = ET.SubElement(tc, "failure", message=g.message, type="GateFailure")
                unit = "" if c is None or c.unit in ("", "1") else f" [{c.unit}]"
                f.text = (f"check {name}{unit}: {g.message}\nvalue: {_num(g.value)}\n"
                          f"bound: min {_num(g.min)}, max {_num(g.max)}\ngates: {result.gates_source}")
                counts["failures"] += 1
            elif g.status == SKIP:
                ET.SubElement(tc, "skipped", message=g.message)
                counts["skipped"] += 1
    if result.nothing_validated:  # never a green suite when nothing was checked
        tc = case("validation", "validation.something_validated")
        ET.SubElement(tc, "failure", message=result.nothing_validated, type="NothingValidated")
        counts["failures"] += 1
    attrs = {k: str(v) for k, v in counts.items()}
    attrs["errors"] = "0"
    for el in (root, suite):
        for k in ("tests", "failures", "errors", "skipped"):
            el.set(k, attrs[k])
        if elapsed_total:
            el.set("time", f"{elapsed_total:.3f}")
    ET.SubElement(suite, "system-out").text = (
        f"{result.source} (sha256 {result.sha256}), vehicle {result.vehicle_name}, hevval {result.hevval_version}: "
        + ("passed" if result.passed else result.nothing_validated
           or f"{len(result.failed_gates)} of {len(result.gates)} gates failed"))
    return root


#: characters XML 1.0 cannot hold (control characters but tab and newline, lone
#: surrogates from undecodable file names, U+FFFE/U+FFFF) and ESC-led terminal sequences
_NOT_XML = re.compile("[\x00-\x08\x0b-\x1f\x7f\ud800-\udfff\ufffe\uffff]")


def _xml_safe(root: ET.Element) -> None:
    """Escape, in place, what a run path or a name from inside a log could bring in
    that would make the document invalid XML (``\x1b`` becomes the text ``\x1b``)."""
    def fix(s):
        return s if s is None or not _NOT_XML.search(s) else _NOT_XML.sub(lambda m: f"\\x{ord(m.group()):02x}"
                                                                            if ord(m.group()) < 0x100
                                                                            else f"\\u{ord(m.group()):04x}", s)
    for el in root.iter():
        el.text, el.tail = fix(el.text), fix(el.tail)
        for k, v in el.attrib.items():
            el.attrib[k] = fix(v)


def dumps(result: ValidationResult) -> str:
    root = to_element(result)
    _xml_safe(root)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write(result: ValidationResult, path: str | os.PathLike) -> None:
    from hevval.core.atomic import write_bytes

    write_bytes(path, dumps(result).encode("utf-8"))
