"""Each MCAP JSON payload must be one whole JSON value.

The reader parses all payloads of a channel in one call, as the text
``[p0,p1,...]``.  A payload that ends inside an object or a string
(``{"a": [1`` followed by ``2]}, {"a": 5}``) would then merge with the next
one and its values would land on the wrong time stamps, while the count of
parsed values can still match.  :func:`first_straddling` finds such a payload
with a few vectorised passes over the text: at every separator the reader
inserted, the nesting depth outside strings must be exactly 1 (inside the
outer array).  Memory: a few arrays of the positions of quotes and brackets.
"""

from __future__ import annotations

import numpy as np


def _real_quotes(b: np.ndarray) -> np.ndarray:
    """Positions of the ``"`` that open or close strings (not escaped by an odd run of backslashes)."""
    q = np.flatnonzero(b == 34)
    bs = np.flatnonzero(b == 92)
    if q.size == 0 or bs.size == 0:
        return q
    starts = np.r_[True, np.diff(bs) != 1]
    run_start = bs[np.flatnonzero(starts)][np.cumsum(starts) - 1]  # first backslash of each one's run
    j = np.searchsorted(bs, q) - 1  # the last backslash before each quote
    jc = np.clip(j, 0, None)
    adjacent = (j >= 0) & (bs[jc] == q - 1)
    run = np.where(adjacent, q - run_start[jc], 0)
    return q[run % 2 == 0]


def first_straddling(text: bytes, lengths: np.ndarray) -> int | None:
    """Index of the first payload that does not end at depth 0 outside a string, or None.

    ``text`` is ``b"[" + b",".join(payloads) + b"]"`` and ``lengths`` the payloads' byte lengths.
    """
    b = np.frombuffer(text, dtype=np.uint8)
    lengths = np.asarray(lengths, dtype=np.int64)
    seps = 1 + np.cumsum(lengths) + np.arange(lengths.size)  # the inserted ',' (and the final ']')
    quotes = _real_quotes(b)
    struct_pos = np.flatnonzero((b == 123) | (b == 91) | (b == 125) | (b == 93))
    outside = np.searchsorted(quotes, struct_pos) % 2 == 0
    struct_pos = struct_pos[outside]
    opening = (b[struct_pos] == 123) | (b[struct_pos] == 91)
    opens, closes = struct_pos[opening], struct_pos[~opening]
    depth = np.searchsorted(opens, seps) - np.searchsorted(closes, seps)
    in_string = np.searchsorted(quotes, seps) % 2 == 1
    bad = (depth != 1) | in_string
    if not bad.any():
        return None
    return int(np.argmax(bad))
