"""A Foxglove layout for the traces of a validation: one Plot panel per check that ran, overlaying
the measured series and the model's (the paper's Figs. 12-14 as Foxglove draws them).

Open the traces written by ``hevval validate RUN --traces checks.mcap`` in Foxglove and import the
layout written by ``--foxglove-layout layout.json`` (Layouts > Import from file).  Each panel plots
``/checks/<check>.experiment`` (measured) and ``/checks/<check>.simulation`` (simulated) against
the log time, in the check's SI unit (in the panel title).  The bench log itself opens beside it:
a native hevval MCAP is one ``/run`` record a sample (``/run.battery.voltage`` ...).

The file is a Foxglove layout as the app exports it (``configById``, ``layout`` -- a mosaic tree of
panel ids split in rows and columns --, ``globalVariables``, ``userNodes``, ``playbackConfig``).
"""

from __future__ import annotations

import json
import os

from hevval.validation.result import OK, ValidationResult

#: colours of the two series in every panel (measured, simulated)
COLOURS = ("#1f77b4", "#d62728")


def _tree(ids: list[str], direction: str = "column"):
    """A balanced mosaic tree over the panel ids, alternating column and row splits."""
    if len(ids) == 1:
        return ids[0]
    half = (len(ids) + 1) // 2
    other = "row" if direction == "column" else "column"
    return {"first": _tree(ids[:half], other), "second": _tree(ids[half:], other), "direction": direction,
            "splitPercentage": round(100.0 * half / len(ids), 1)}


def layout(checks: list[tuple[str, str, str]], topic: str = "/checks") -> dict:
    """The layout for ``checks`` -- ``[(name, title, unit)]`` -- whose traces are on ``topic/<name>``."""
    config, ids = {}, []
    for k, (name, title, unit) in enumerate(checks):
        pid = f"Plot!hevval{k}"
        ids.append(pid)
        config[pid] = {
            "title": f"{title} [{unit}]: measured vs simulated",
            "paths": [{"value": f"{topic}/{name}.{part}", "enabled": True, "timestampMethod": "receiveTime",
                       "label": label, "color": colour}
                      for part, label, colour in (("experiment", "measured", COLOURS[0]),
                                                  ("simulation", "simulated", COLOURS[1]))],
            "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True, "legendDisplay": "floating",
            "showPlotValuesInLegend": False, "isSynced": True, "xAxisVal": "timestamp", "sidebarDimension": 240,
        }
    if not ids:  # nothing ran: a raw-message panel on the run record, so the layout still opens
        ids, config = ["RawMessages!hevval"], {"RawMessages!hevval": {"topicPath": "/run", "diffEnabled": False,
                                                                     "diffMethod": "custom", "diffTopicPath": "",
                                                                     "showFullMessageForDiff": False}}
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "linkedGlobalVariables": [],
            "playbackConfig": {"speed": 1.0}, "layout": _tree(ids)}


def check_path(path: str | os.PathLike) -> None:
    from pathlib import Path

    from hevval.core.errors import HevvalInputError

    if Path(path).suffix.lower() != ".json":
        raise HevvalInputError(path, "a Foxglove layout is written as .json")


def write(result: ValidationResult, path: str | os.PathLike) -> None:
    """The layout of the checks of ``result`` that ran, as JSON (atomically)."""
    from hevval.core.atomic import write_text
    from hevval.report.traces import TOPIC

    checks = [(c.name, c.title, c.unit) for c in result.checks if c.status == OK]
    write_text(path, json.dumps(layout(checks, TOPIC), indent=2) + "\n")
