"""Properties of the identification helpers (hypothesis, fixed seed, bounded examples)."""

from __future__ import annotations

import math
import tomllib

import numpy as np
from hypothesis import example, given, settings, strategies as st

from hevval.identify import lsq
from hevval.identify.writer import drop_sections, section_text, toml_value

finite = st.floats(-1e12, 1e12, allow_nan=False, allow_infinity=False)
text = st.text(st.characters(blacklist_categories=("Cs",)), max_size=30)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.lists(st.floats(0, 1), min_size=1, max_size=50), st.floats(0.01, 0.3), st.floats(0, 0.5),
       st.floats(0.01, 0.5))
def test_hat_basis_interpolates_like_numpy(x, step, lo, span):
    knots = lsq.knot_axis(lo, lo + span, step)
    assert np.all(np.diff(knots) > 0) and knots[0] == lo
    y = np.sin(7 * knots)
    b = lsq.hat_basis(np.asarray(x), knots)
    assert np.allclose(b.sum(axis=1), 1.0)
    assert np.allclose(b @ y, np.interp(x, knots, y), atol=1e-12)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.dictionaries(st.from_regex(r"[a-z][a-z0-9_]{0,10}", fullmatch=True),
                       st.one_of(finite, st.integers(-10**9, 10**9), st.booleans(), text,
                                 st.lists(finite, max_size=5)), max_size=8))
@example({"note": 'a "quoted" \\ back\nslash', "x": 1e-300})
@example({"note": "del \x7f tab \t nul \x00"})
def test_written_toml_reads_back(keys):
    doc = tomllib.loads(section_text("battery", keys))["battery"]
    assert set(doc) == set(keys)
    for k, v in keys.items():
        got = doc[k]
        if isinstance(v, float):
            assert math.isclose(got, v, rel_tol=1e-7, abs_tol=0.0) or got == v
        elif isinstance(v, list):
            assert all(math.isclose(a, b, rel_tol=1e-7) or a == b for a, b in zip(got, v))
        else:
            assert got == v


def test_drop_sections_keeps_the_rest_verbatim():
    src = "name = 'x'\n[engine]  # the engine\nidle = 1\n[battery]\na = 1\n[battery.sub]\nb = 2\n[body]\nm = 3\n"
    out = drop_sections(src, {"battery"})
    assert out == "name = 'x'\n[engine]  # the engine\nidle = 1\n[body]\nm = 3\n"
    assert toml_value(float("inf")) == "inf"
