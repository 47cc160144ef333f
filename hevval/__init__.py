"""hevval: validate hybrid-electric powertrain models against bench measurements.

Every log is a :class:`~hevval.core.run.Run`; readers in :mod:`hevval.ingest` map each
file format onto the canonical channels of :mod:`hevval.core.channels`; the subsystem
models of :mod:`hevval.models` are plain functions of arrays; the checks of the
paper's Table 2 (:mod:`hevval.validation.checks`) drive them with measured inputs and
:mod:`hevval.metrics` scores them.

The Python API a user calls is exported here, lazily (``import hevval`` imports no numpy, so
``hevval --help`` stays instant; each name loads its module when first used)::

    import hevval
    run = hevval.read("run.mcap")                                  # any supported log -> Run
    result = hevval.validate_file("run.mcap")                      # checks, metrics, gates, verdict
    hevval.write_outputs(result, html="report.html", json="out.json")
    sim = hevval.simulate("ctcbc")                                 # forward simulation with the HCU
    vehicle = hevval.load_vehicle("datasets/vehicles/reference_bus")

References
----------
Modeling and Control Strategy Development of a Parallel Hybrid Electric Bus (the paper whose
models, checks, Tables 2-5 and control strategies hevval implements).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: public name -> (module, attribute); loaded on first use (PEP 562)
_API = {
    "Run": ("hevval.core.run", "Run"),
    "HevvalInputError": ("hevval.core.errors", "HevvalInputError"),
    "read": ("hevval.ingest", "read"),
    "write": ("hevval.ingest", "write"),
    "load_vehicle": ("hevval.models.params", "load_vehicle"),
    "validate": ("hevval.validation.pipeline", "validate"),
    "validate_file": ("hevval.validation.pipeline", "validate_file"),
    "write_outputs": ("hevval.report", "write_outputs"),
    "simulate": ("hevval.sim.simulate", "simulate"),
    "identify_files": ("hevval.identify.job", "identify_files"),
    "validate_campaign": ("hevval.campaign.orchestrate", "validate_campaign"),
    "simulate_campaign": ("hevval.campaign.orchestrate", "simulate_campaign"),
}

__all__ = ["__version__", *_API]

if TYPE_CHECKING:  # for type checkers and IDEs; at run time the names load lazily
    from hevval.campaign.orchestrate import simulate_campaign, validate_campaign
    from hevval.core.errors import HevvalInputError
    from hevval.core.run import Run
    from hevval.identify.job import identify_files
    from hevval.ingest import read, write
    from hevval.models.params import load_vehicle
    from hevval.report import write_outputs
    from hevval.sim.simulate import simulate
    from hevval.validation.pipeline import validate, validate_file


def __getattr__(name: str) -> Any:
    try:
        module, attr = _API[name]
    except KeyError:
        raise AttributeError(f"module 'hevval' has no attribute {name!r}") from None
    import importlib

    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
