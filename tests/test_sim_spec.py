"""The one spec of the compiled loop (hevval/sim/spec.py) and what is generated from it."""

from __future__ import annotations

import numpy as np
import pytest

from hevval.sim import _records, layout, spec


def test_the_generated_records_are_the_specs():
    """``hevval/sim/_records.py`` is what ``python -m hevval.sim.spec`` writes: a spec edited
    without regenerating (a field added, renamed or moved) fails here."""
    assert spec.RECORDS_FILE.read_text(encoding="utf-8") == spec.generate()


def test_the_flat_vector_is_the_records_one_after_the_other():
    names = [f for _r, _d, fields in spec.PARAMETERS for f, _u, _m in fields]
    assert list(layout.PARAMS) == names and len(set(names)) == len(names)


def test_each_field_of_the_parameter_record_reads_its_own_slot():
    """Every field of ``params(P)``, compiled and as Python, is the slot of its name: a builder
    that read a neighbour's slot (two parameters swapped) fails."""
    P = np.arange(layout.N_PARAMS, dtype=float) * 1.5 + 0.25
    for p in (_records.params(P), _records.params.py_func(P)):
        assert p._fields == tuple(r for r, _d, _f in spec.PARAMETERS)
        for rec, _d, fields in spec.PARAMETERS:
            sub = getattr(p, rec)
            assert sub._fields == tuple(f for f, _u, _m in fields)
            for f, _u, _m in fields:
                assert getattr(sub, f) == P[getattr(layout, "P_" + f.upper())], (rec, f)


def test_every_state_record_has_its_specs_fields():
    for rec, _doc, fields in spec.STATES:
        cls = getattr(_records, "".join(w.capitalize() for w in rec.split("_")) + "State")
        assert cls._fields == tuple(f[0] for f in fields)
        assert all(t in spec.STATE_TYPES for _f, t, _u, _m in fields)


def test_the_jit_and_the_ahead_of_time_module_have_the_specs_one_signature():
    """The JIT is compiled eagerly for :func:`spec.loop_signature` only, and the AOT build exports
    the same string; its tables are :data:`layout.TABLES` in order, with their dimensions."""
    from numba.core import sigutils

    from hevval.sim import _aot_build
    from hevval.sim.loop import run_loop

    sig = spec.loop_signature()
    assert _aot_build.signature() == sig
    args, _ret = sigutils.normalize_signature(sig)
    assert run_loop.signatures == [args]
    tables = args[1:1 + len(layout.TABLES)]
    assert [a.ndim for a in tables] == list(layout.TABLE_NDIM)
    assert all(a.dtype.name == "float64" and a.layout == "C" for a in tables)
    import inspect

    assert len(args) == len(inspect.signature(run_loop.py_func).parameters)


def test_the_row_writer_is_generated_from_the_record_list():
    """``write_row`` writes each subsystem's tuple into its channels' columns: a RECORD list
    whose subsystems are not contiguous is refused, and the writer's arguments are the groups."""
    import inspect

    assert [g for g, _c in spec.record_groups()] == list(inspect.signature(_records.write_row.py_func).parameters)[1:]
    assert [c for _g, chans in spec.record_groups() for c in chans] == list(layout.RECORD)
    saved = spec.RECORD
    try:
        spec.RECORD = ("engine.speed", "motor.torque", "engine.torque")
        with pytest.raises(ValueError, match="not contiguous"):
            spec.record_groups()
    finally:
        spec.RECORD = saved
