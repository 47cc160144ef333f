"""CSV written in bulk: the bytes pandas' ``DataFrame.to_csv`` writes, twenty times faster.

pandas formats each float with numpy's ``str`` (the shortest decimal that reads
back to the same double, as Python's ``repr``), NaN as an empty cell, and
``inf``/``-inf`` spelled out.  orjson formats a whole block of floats in one
call with the same shortest digits; it differs from ``repr`` only in how it
spells numbers below 1e-4 (``1e-5`` and ``0.00001`` where ``repr`` writes
``1e-05``) and in writing NaN and infinities as ``null``.  Those cells -- rare
in a run -- are re-spelled with ``repr``; then the separators at row ends
become newlines.  ``tests/test_bulkwrite.py`` compares the bytes with pandas.
"""

from __future__ import annotations

import csv
import io

import numpy as np

BLOCK = 4096  # rows per orjson call


def header(names: list[str]) -> bytes:
    """The header line as pandas writes it (names quoted only where the csv module must)."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(names)
    return buf.getvalue().encode()


def _block(vals: np.ndarray) -> bytes:
    """Rows of ``vals`` (rows x columns, float64) as CSV lines."""
    import orjson

    flat = vals.reshape(-1)
    body = orjson.dumps(flat, option=orjson.OPT_SERIALIZE_NUMPY)[1:-1]
    with np.errstate(invalid="ignore"):
        odd = np.isinf(flat) | ((np.abs(flat) < 1e-4) & (flat != 0))
    if odd.any():  # splice repr's spelling in place of orjson's, cell by cell, between untouched runs
        at = np.flatnonzero(odd)
        seps = np.flatnonzero(np.frombuffer(body, np.uint8) == 44)
        starts = np.concatenate(([0], seps + 1))[at]
        ends = np.append(seps, len(body))[at]
        pieces: list = [b""] * (2 * at.size + 1)
        pieces[0::2] = [body[i:j] for i, j in zip(np.append(0, ends).tolist(), np.append(starts, len(body)).tolist())]
        pieces[1::2] = "\0".join(map(repr, flat[at].tolist())).encode().split(b"\0")
        body = b"".join(pieces)
    text = np.frombuffer(body + b",", np.uint8).copy()
    commas = np.flatnonzero(text == 44)
    text[commas[vals.shape[1] - 1::vals.shape[1]]] = 10  # the comma after a row's last cell ends the line
    return text.tobytes().replace(b"null", b"")


def write_csv(f, names: list[str], columns: list[np.ndarray], text: tuple[str, np.ndarray] | None = None) -> None:
    """Write ``columns`` (equal lengths) under ``names`` as CSV to the binary file ``f``;
    ``text`` = (name, strings) adds one column of plain text (no commas, quotes or line
    breaks: ISO time stamps) as the second column."""
    f.write(header(names[:1] + [text[0]] + names[1:] if text is not None else names))
    if not columns:
        return
    cols = [np.asarray(c, dtype=float) for c in columns]
    n = cols[0].size
    for a in range(0, n, BLOCK):
        b = min(n, a + BLOCK)
        vals = np.empty((b - a, len(cols)))
        for j, c in enumerate(cols):
            vals[:, j] = c[a:b]
        body = _block(vals)
        if text is not None:  # splice the text cell in after each row's first cell
            lines = body.split(b"\n")[:-1]
            cells = [x.encode() for x in text[1][a:b].tolist()]
            body = b"".join(head + b"," + cell + (b"," + tail if sep else b"") + b"\n"
                            for (head, sep, tail), cell in zip((ln.partition(b",") for ln in lines), cells))
        f.write(body)
