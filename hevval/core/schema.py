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


# ----------------------------------------------------------------------------- keys: nothing forgiven silently
#: ``spec`` value that accepts any key (tables whose keys are data: bus labels, provenance)
ANY = "*"


def edit_distance(a: str, b: str) -> int:
    """Edits (insert, delete, substitute, swap two neighbours) that turn ``a`` into ``b``
    (optimal string alignment distance; a swapped pair is one typo, not two)."""
    if a == b:
        return 0
    prev2: list[int] = []
    prev = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        cur = [i] + [0] * len(b)
        for j, cb in enumerate(b, 1):
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (ca != cb))
            if i > 1 and j > 1 and ca == b[j - 2] and a[i - 2] == cb:
                cur[j] = min(cur[j], prev2[j - 2] + 1)
        prev2, prev = prev, cur
    return prev[-1]


def _abbreviates(word: str, full: str) -> bool:
    """``word`` is ``full`` with letters left out, from the same first letter (``j1939_sa`` of
    ``j1939_source_address``, ``tz`` of ``timezone``, ``curent`` of ``current``)."""
    if not word or not full or word[0] != full[0] or len(word) >= len(full):
        return False
    it = iter(full)
    return all(ch in it for ch in word)


def nearest(word: str, choices) -> str | None:
    """The one of ``choices`` ``word`` most likely meant (case ignored): one it abbreviates
    (the shortest such), else the fewest edits (:func:`edit_distance`), then the longest
    shared beginning (``rate`` -> ``rate_hz``), then alphabetical."""
    choices = [c for c in choices if isinstance(c, str)]
    if not choices:
        return None
    w = word.lower()

    def score(c: str):
        cl = c.lower()
        prefix = next((k for k, (x, y) in enumerate(zip(w, cl)) if x != y), min(len(w), len(cl)))
        if _abbreviates(w, cl):
            return 0, len(cl) - len(w), -prefix, c
        return 1, edit_distance(w, cl), -prefix, c

    return min(choices, key=score)


def _label(key: str, table: bool) -> str:
    return f"[{key}]" if table else f"'{key}'"


def close_enough(word: str, candidate: str) -> bool:
    """``candidate`` is a plausible meaning of ``word``: an abbreviation of it, or at most
    a third of its letters (and at least 2) edited."""
    w, c = word.lower(), candidate.lower()
    return _abbreviates(w, c) or edit_distance(w, c) <= max(2, len(w) // 3)


def check_keys(path, doc: dict, spec: dict, where: str = "", noun=None, hidden=()) -> None:
    """Refuse every key of ``doc`` that ``spec`` does not know, recursively.

    ``spec`` maps each valid key to ``None`` (any value) or to the spec of its sub-table;
    the key :data:`ANY` stands for every other key.  An unknown key is a
    :class:`~hevval.core.errors.HevvalInputError` naming ``path``, where it is (``where``:
    the table, e.g. ``"time"``; sub-tables are named ``can.isotp``), the key, the valid
    ones and the nearest of them (when one is close, :func:`close_enough`)::

        m.toml: [time] unknown key 'rate' (known: rate_hz, source, unit) - did you mean 'rate_hz'?

    ``noun`` names what the keys are: a string, or one per level (``("check", "metric")``);
    default "key", or "table" for a top-level table.  ``hidden`` keys are valid but not
    listed (``[default]`` of a gate file).  A misspelt key is never ignored: ignoring it
    ends in an unrelated error, or in none.
    """
    if not isinstance(doc, dict):
        return
    nouns = (noun,) if isinstance(noun, str) or noun is None else tuple(noun)
    for key, value in doc.items():
        if key in spec:
            sub = spec[key]
        elif ANY in spec:
            sub = spec[ANY]
        else:
            known = [k for k in spec if k != ANY and k not in hidden]  # in the order the spec gives
            table = isinstance(value, dict) and not where
            what = nouns[0] or ("table" if table else "key")
            near = nearest(str(key), [k for k in spec if k != ANY])
            shown = ", ".join(known[:24]) + (" ..." if len(known) > 24 else "")
            hint = (f" - did you mean {_label(near, table and isinstance(spec.get(near), dict))}?"
                    if near and close_enough(str(key), near) else "")
            raise HevvalInputError(path, f"{f'[{where}] ' if where else ''}unknown {what} "
                                         f"{_label(excerpt(str(key)), table)} (known: {shown or 'none'}){hint}")
        if isinstance(sub, dict) and isinstance(value, dict):
            check_keys(path, value, sub, f"{where}.{key}" if where else str(key), nouns[1:] or None)


# ----------------------------------------------------------------------------- files named by a file, where labs keep them
def named_file(owner: str | os.PathLike, name, key: str, what: str = "file") -> Path:
    """The file ``name`` given under ``key`` in the file ``owner``: a relative name is
    resolved from ``owner``'s folder (``../dbc/pt.dbc`` and absolute paths are fine: labs
    keep shared DBCs in one folder beside their mappings).  It must be a regular file
    below :data:`hevval.core.limits.MAX_DATA_FILE` (:func:`data_file`); its contents are
    never echoed, and the name reaches messages escaped (:func:`~hevval.core.errors.excerpt`)."""
    if not isinstance(name, str) or not name or "\x00" in name:
        raise HevvalInputError(owner, f"{key}: expected a file name, got {excerpt(repr(name))}")
    base = Path(owner).parent
    try:
        target = Path(os.path.abspath(base / os.path.expanduser(name)))
        target = target.resolve()  # symlinks followed once here, so every later open sees one file
    except (OSError, RuntimeError, ValueError) as e:  # a symlink loop, a name too long
        raise HevvalInputError(owner, f"{key}: cannot resolve {excerpt(name)}: "
                                      f"{getattr(e, 'strerror', None) or type(e).__name__}") from None
    if not target.exists():
        raise HevvalInputError(owner, f"{key}: {what} {excerpt(name)} not found (looked for {excerpt(str(target), 200)})")
    data_file(target, what)
    return target
