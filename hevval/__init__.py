"""hevval: validate hybrid-electric powertrain models against bench measurements.

Every log is a :class:`~hevval.core.run.Run`; readers in :mod:`hevval.ingest` map each
file format onto the canonical channels of :mod:`hevval.core.channels`; the subsystem
models of :mod:`hevval.models` are plain functions of arrays; the checks of the
paper's Table 2 (:mod:`hevval.validation.checks`) drive them with measured inputs and
:mod:`hevval.metrics` scores them.
"""

__version__ = "0.1.0"
