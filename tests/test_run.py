"""The one resampler: linear for continuous, previous-value hold for discrete, over the overlap."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from hevval.core.errors import HevvalInputError
from hevval.core.run import Run, Signal


def test_multi_rate_channels_on_one_base():
    t100 = np.arange(0, 10.0001, 0.01)
    t10 = np.arange(0.05, 9.9501, 0.1)
    signals = {
        "battery.current": Signal(t100, np.sin(t100)),
        "amt.gear": Signal(t10, np.floor(t10 / 2)),
    }
    run = Run.from_signals(signals, rate=20.0)
    # overlap is [0.05, 9.95]
    assert run.t[0] == 0 and run.t[-1] == pytest.approx(9.9)
    grid = 0.05 + run.t
    np.testing.assert_allclose(run["battery.current"], np.interp(grid, t100, np.sin(t100)), rtol=0, atol=1e-12)
    # previous-value hold, not interpolation: gear changes exactly at its sample times
    expected = np.floor(t10[np.searchsorted(t10, grid + 1e-9, side="right") - 1] / 2)
    np.testing.assert_array_equal(run["amt.gear"], expected)
    assert set(np.unique(run["amt.gear"])) <= {0, 1, 2, 3, 4}
    assert run.kinds["amt.gear"] == "discrete" and run.kinds["battery.current"] == "continuous"
    assert run.rate == pytest.approx(20.0)


def test_decimal_and_nanosecond_times_are_the_same_numbers():
    ns = np.arange(0, 200) * 50_000_000 + 123
    t_ns = (ns - ns[0]) / 1e9
    t_dec = np.array([float(repr(float(x))) for x in np.round(t_ns, 9)])
    v = np.random.default_rng(1).normal(size=ns.size)
    a = Run.from_signals({"battery.voltage": Signal(t_ns, v)})
    b = Run.from_signals({"battery.voltage": Signal(t_dec, v)})
    np.testing.assert_array_equal(a["battery.voltage"], b["battery.voltage"])


@pytest.mark.parametrize("t,what", [
    ([0.0, 0.1, 0.1, 0.2], "duplicated"),
    ([0.0, 0.2, 0.1, 0.3], "not increasing"),
])
def test_bad_timestamps(t, what):
    with pytest.raises(HevvalInputError, match=what):
        Run.from_signals({"battery.voltage": Signal(t, np.ones(4))}, path="x.csv")


def test_nan_values_are_gaps_and_an_empty_channel_is_dropped():
    # NaN is a gap (as an MCAP null is): the samples around it are interpolated
    run = Run.from_signals({"battery.voltage": Signal([0, 0.1, 0.2], [1, np.nan, 3]),
                            "battery.current": Signal([0, 0.1, 0.2], [np.nan, 5, np.nan])}, rate=10, path="x.csv")
    np.testing.assert_allclose(run["battery.voltage"], [1, 2, 3], rtol=0, atol=1e-12)
    assert "battery.current" not in run and "battery.current" in run.meta.extra["dropped_channels"]
    with pytest.raises(HevvalInputError, match=r"x.csv: channel 'battery.voltage': fewer than 2 samples"):
        Run.from_signals({"battery.voltage": Signal([0, 0.1, 0.2], [np.nan, 1, np.inf])}, path="x.csv")


def test_no_overlap():
    with pytest.raises(HevvalInputError, match="do not overlap"):
        Run.from_signals({"a.x": Signal([0, 1], [0, 1]), "b.y": Signal([5, 6], [0, 1])})


def test_window_and_resample():
    run = Run.from_arrays(np.arange(0, 10, 0.01), {"vehicle.speed": np.arange(1000) * 0.01})
    w = run.window(2.0, 3.0)
    assert w.t[0] == 0 and w["vehicle.speed"][0] == pytest.approx(2.0) and len(w) == 101
    r = run.resample(20.0)
    assert r.rate == pytest.approx(20.0)
    np.testing.assert_allclose(r["vehicle.speed"], r.t, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(hs.integers(5, 300), hs.floats(1.0, 200.0), hs.floats(1.0, 100.0))
def test_resampling_a_linear_signal_is_exact(n, src_rate, rate):
    t = np.arange(n) / src_rate
    run = Run.from_signals({"vehicle.speed": Signal(t, 3.0 * t + 1.0)}, rate=rate) if t[-1] >= 1 / rate else None
    if run is None:
        return
    np.testing.assert_allclose(run["vehicle.speed"], 3.0 * run.t + 1.0, atol=1e-9)
    assert run.t[-1] <= t[-1] + 1e-9
