"""Subsystem models of the parallel hybrid bus, as plain functions of arrays.

One module per component (:mod:`engine`, :mod:`motor`, :mod:`battery`,
:mod:`clutch`, :mod:`amt`, :mod:`vehicle`); parameters come from
:func:`hevval.models.params.load_vehicle`.  Equation numbers refer to the
paper's model section; they are listed in ``docs/models.md``.
"""

from hevval.models.params import Vehicle, default_vehicle_dir, load_vehicle

__all__ = ["Vehicle", "load_vehicle", "default_vehicle_dir"]
