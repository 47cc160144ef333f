"""Fuzzing every reader with hypothesis (issue 10, item 6): a short bounded run here.

Each example is a seed file of the format (``tests/_fuzz_targets.py``) with a
few random byte-level edits; hevval must answer with a
:class:`~hevval.core.errors.HevvalInputError` or a result, never another
exception.  Fixed seed (``derandomize``), no example database, a bounded
number of examples per reader.  ``benchmarks/fuzz.py`` runs the same targets
for minutes; the crashing inputs it found are committed under
``tests/data/fuzz-regressions/`` and replayed by the last test.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import _fuzz_targets as F

EXAMPLES = {"mf4": 15, "blf": 25, "vehicle": 25}


@pytest.mark.parametrize("target", F.TARGETS)
def test_reader_survives_mutated_seeds(target, tmp_path):
    seeds = F.seeds(target)
    assert seeds, f"no seed files for {target}"
    F.run(target, seeds[0], tmp_path)  # the unmutated seed is read (or refused) too

    @settings(max_examples=EXAMPLES.get(target, 40), deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(which=st.integers(0, len(seeds) - 1), seed=st.integers(0, 2**32 - 1))
    def one(which, seed):
        F.run(target, F.mutate(np.random.default_rng(seed), seeds[which]), tmp_path)

    one()


@pytest.mark.parametrize("target,path", F.regression_inputs() or [pytest.param(None, None, marks=pytest.mark.skip)],
                         ids=lambda x: getattr(x, "name", str(x)))
def test_committed_crash_inputs_are_read_or_refused(target, path, tmp_path):
    data = path.read_bytes()
    if path.suffix == ".gz":  # the larger ones are stored gzipped
        import gzip

        data = gzip.decompress(data)
    F.run(target, data, tmp_path)


_json = st.recursive(st.none() | st.booleans() | st.floats(allow_nan=False, allow_infinity=False) | st.integers(-10**6, 10**6)
                     | st.text(alphabet='ab"\\[]{},: ', max_size=6),
                     lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text('ab"\\[{', max_size=3), kids,
                                                                                max_size=3), max_leaves=8)


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(values=st.lists(_json, min_size=2, max_size=6), picks=st.lists(st.integers(0, 10**6), min_size=5, max_size=5))
@example(values=[",", None], picks=[0] * 5)  # cut at the comma inside the string ","
@example(values=['a\\",', None], picks=[0] * 5)  # ... after an escaped backslash, before the closing quote
def test_straddling_payloads_are_found_exactly_as_a_per_message_parse_finds_them(values, picks):
    """``first_straddling`` against orjson on each payload alone.  The values' joined text is
    re-cut at other commas (inside nested values or strings too): the whole text, and so the
    count of values, stays the same, so only this check can tell that a payload straddles.
    It must flag a payload exactly when some payload is not one JSON value on its own, and
    the one it names is such a payload (the first that ends inside a value; an earlier one
    may hold two values, which the count alone cannot see)."""
    import orjson

    from hevval.ingest._json_bounds import first_straddling

    body = b",".join(orjson.dumps(v) for v in values)
    commas = [i for i, c in enumerate(body) if c == ord(",")]
    chosen = sorted({commas[p % len(commas)] for p in picks[:len(values) - 1]})
    if len(chosen) != len(values) - 1:
        return  # two picks fell on one comma
    edges = [-1, *chosen, len(body)]
    payloads = [body[a + 1:b] for a, b in zip(edges, edges[1:])]
    text = b"[" + b",".join(payloads) + b"]"
    assert len(orjson.loads(text)) == len(payloads)  # what the reader's count check sees: no help

    def alone(p):
        try:
            orjson.loads(p)
            return True
        except orjson.JSONDecodeError:
            return False

    ok = [alone(p) for p in payloads]
    found = first_straddling(text, [len(p) for p in payloads])
    assert (found is None) == all(ok)
    assert found is None or not ok[found]
