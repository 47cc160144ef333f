"""Reporters: each reads only a :class:`~hevval.validation.result.ValidationResult` (or a
comparison result) and writes one output; none computes a metric.

* :mod:`terminal` -- the Table-3-like table (rich)
* :mod:`json_report` -- every metric, gate verdict and the provenance
* :mod:`traces` -- the aligned experiment/simulation series (CSV or Parquet)
* :mod:`html_report` -- one self-contained, offline HTML report (Figs. 12-14, 17; Tables 3, 5)
* :mod:`rerun` -- a Rerun recording with a prepared blueprint
* :mod:`junit` -- JUnit XML, one test case per check and gate, for CI
* :mod:`sections` -- the generic report structure html and rerun draw from
"""

#: output name -> reporter module, where the module's name is not the output's (no stdlib-shadowing modules)
MODULES = {"json": "json_report", "html": "html_report"}


def write_outputs(result, **paths) -> None:
    """Write each requested report: ``paths`` maps a reporter module name
    (``json``, ``traces``, ...) to an output path or None.

    Paths are checked before anything is written, so a bad suffix leaves no
    partial set of outputs behind.
    """
    import importlib

    chosen = {name: p for name, p in paths.items() if p is not None}
    modules = {name: importlib.import_module(f"hevval.report.{MODULES.get(name, name)}") for name in chosen}
    for name, p in chosen.items():
        check = getattr(modules[name], "check_path", None)
        if check is not None:
            check(p)
    for name, p in chosen.items():
        modules[name].write(result, p)
