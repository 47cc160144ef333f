"""Fuzzing every reader with hypothesis (issue 10, item 6): a short bounded run here.

Each example is a seed file of the format (``tests/_fuzz_targets.py``) with a
few random byte-level edits; hevval must answer with a
:class:`~hevval.errors.HevvalInputError` or a result, never another
exception.  Fixed seed (``derandomize``), no example database, a bounded
number of examples per reader.  ``benchmarks/fuzz.py`` runs the same targets
for minutes; the crashing inputs it found are committed under
``tests/data/fuzz-regressions/`` and replayed by the last test.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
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
