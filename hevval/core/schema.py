"""Typed, range-checked values of TOML files and the data files they name.

One mechanism for every TOML file hevval reads (mapping, gate file,
vehicle): a value of the wrong type, out of its range or non-finite is a
:class:`~hevval.core.errors.HevvalInputError` naming the file, the key and what
was expected, e.g. ``channels."engine.speed".scale: expected a finite
number, got 'abc'``.

A file name inside such a file (a DBC, a CSV map, the ECMS tables) is
resolved against the directory of the file that names it and must stay
under it, symlinks resolved (:func:`inside`); the file it reaches must be a
regular file below :data:`hevval.core.limits.MAX_DATA_FILE` (:func:`data_file`).
A file given on the command line is the user's choice and is not confined.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from hevval.core.errors import HevvalInputError, excerpt


def _range(lo, hi, lo_open: bool) -> str:
    if lo is not None and hi is not None:
        return f" in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
    if lo is not None:
        return f" {'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f" <= {hi:g}"
    return ""


def number(path, key: str, v, lo: float | None = None, hi: float | None = None, lo_open: bool = False) -> float:
    """``v`` as a float: an int or float (not a bool), finite, within ``[lo, hi]``
    (``(lo, hi]`` when ``lo_open``)."""
    want = f"expected a finite number{_range(lo, hi, lo_open)}"
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise HevvalInputError(path, f"{key}: {want}, got {excerpt(repr(v))}")
    try:
        f = float(v)
    except OverflowError:  # an integer too large for a float
        raise HevvalInputError(path, f"{key}: {want}, got {excerpt(repr(v))}") from None
    if not math.isfinite(f) or (lo is not None and (f <= lo if lo_open else f < lo)) or (hi is not None and f > hi):
        raise HevvalInputError(path, f"{key}: {want}, got {excerpt(repr(v))}")
    return f


def depth(doc, limit: int) -> int:
    """Nesting depth of tables and arrays in ``doc`` (iterative: no recursion to exhaust);
    -1 as soon as it exceeds ``limit``."""
    stack = [(doc, 1)]
    deepest = 0
    while stack:
        node, d = stack.pop()
        if d > limit:
            return -1
        deepest = max(deepest, d)
        children = node.values() if isinstance(node, dict) else node
        stack.extend((c, d + 1) for c in children if isinstance(c, (dict, list)))
    return deepest


def inside(owner: str | os.PathLike, name, key: str) -> Path:
    """The file ``name`` given under ``key`` in the file ``owner``, resolved against
    ``owner``'s directory; refused unless it stays under that directory (symlinks
    resolved, so neither ``../..``, an absolute path nor a link leads out)."""
    if not isinstance(name, str) or not name:
        raise HevvalInputError(owner, f"{key}: expected a file name, got {excerpt(repr(name))}")
    base = Path(owner).resolve().parent
    target = (base / name).resolve()
    if not target.is_relative_to(base):
        raise HevvalInputError(owner, f"{key}: {excerpt(name)!s} leads outside {base} (files named in a "
                                      "mapping or vehicle file must lie in its folder or below; give other "
                                      "files on the command line)")
    return target


def data_file(path: str | os.PathLike, what: str) -> Path:
    """``path`` if it is a regular file no larger than :data:`~hevval.core.limits.MAX_DATA_FILE`
    (a device such as ``/dev/zero``, a FIFO or a directory is refused before it is opened)."""
    from hevval.core.limits import MAX_DATA_FILE

    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise HevvalInputError(p, f"{what} not found") from None
    except OSError as e:
        raise HevvalInputError(p, f"cannot read {what}: {e.strerror}") from None
    import stat

    if stat.S_ISDIR(st.st_mode):
        raise HevvalInputError(p, f"{what} is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise HevvalInputError(p, f"{what} is not a regular file (a device, FIFO or socket)")
    MAX_DATA_FILE.check(p, st.st_size, what)
    return p
