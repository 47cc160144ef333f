"""Batch of variants: the same numbers as one-by-one simulation, ordered by variant."""

import pytest

from hevval.core.errors import HevvalInputError
from hevval.sim.batch import run_batch
from hevval.sim.simulate import simulate


def test_batch_matches_single_runs():
    variants = [{"mass": 15230.0, "mu_star": 2.6}, {"mass": 18000.0, "mu_star": 2.6}, {"mass": 15230.0, "mu_star": 3.2}]
    out = run_batch("ece15", variants, workers=2)
    assert len(out) == 3
    single = simulate("ece15", mu=2.6, record=False).summary
    # the batch runs numba's JIT on its threads, a single run the ahead-of-time loop
    # (hevval.sim.aot): the two compilations agree to about 1e-9
    assert out[0].fuel_kg == pytest.approx(single.fuel_kg, rel=1e-8)
    assert out[1].fuel_kg > out[0].fuel_kg  # a heavier bus burns more
    assert out[2].soc_final > out[0].soc_final  # dearer electricity charges more


def test_batch_rejects_unknown_parameters():
    with pytest.raises(HevvalInputError, match="unknown parameter"):
        run_batch("ece15", [{"weight": 1.0}])
