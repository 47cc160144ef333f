"""Cycle loading and statistics against the published figures (datasets/cycles/README.md)."""

import numpy as np
import pytest

from hevval.core.errors import HevvalInputError
from hevval.sim.cycles import SHIPPED, load_cycle

# (duration s, distance km, max km/h, mean km/h incl. stops) from PROVENANCE-cycles-maps.md,
# where the cycle's published statistics agree with the file (DieselNet / EPA)
PUBLISHED = {
    "ece15": (195.0, 0.994, 50.0, 18.35),
    "manhattan": (1089.0, 3.33, 40.88, 11.0),
    "hwfet": (765.0, 16.51, 96.5, 77.7),
    "ctcbc": (1313.0, 5.83, 60.0, 16.1),  # literature values, unverified against the standard
}


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_stats_match_published(name):
    s = load_cycle(name).stats()
    dur, km, vmax, vmean = PUBLISHED[name]
    assert s["duration_s"] == pytest.approx(dur, abs=1.0)
    assert s["distance_km"] == pytest.approx(km, rel=0.015)
    assert s["max_speed_kmh"] == pytest.approx(vmax, abs=0.2)
    assert s["mean_speed_kmh"] == pytest.approx(vmean, rel=0.01)


def test_stats_match_provenance_table():
    import pandas as pd
    from hevval.sim.cycles import cycles_dir

    pub = pd.read_csv(cycles_dir() / "published_stats.csv").set_index("cycle")
    for name in SHIPPED:
        s = load_cycle(name).stats()
        assert s["distance_km"] == pytest.approx(pub.loc[name, "distance_km"], abs=1e-3)
        assert s["max_speed_kmh"] == pytest.approx(pub.loc[name, "vmax_kmh"], abs=0.01)
        assert s["mean_speed_kmh"] == pytest.approx(pub.loc[name, "vmean_incl_stops_kmh"], abs=0.01)
        assert s["mean_driving_speed_kmh"] == pytest.approx(pub.loc[name, "vmean_driving_kmh"], abs=0.01)


def test_aliases_and_case():
    assert load_cycle("ECE-15").name == "ece15"
    assert load_cycle("CTCBC").duration == load_cycle("ctcbc").duration


def test_user_cycle_units(tmp_path):
    p = tmp_path / "mine.csv"
    p.write_text("time_s,speed_mph\n0,0\n10,10\n20,0\n")
    c = load_cycle(str(p))
    assert c.name == "mine"
    assert c.max_speed == pytest.approx(4.4704)
    assert c.distance == pytest.approx(44.704)
    p2 = tmp_path / "m2.csv"
    p2.write_text("t,speed_mps\n5,0\n6,1\n")
    c2 = load_cycle(p2)
    np.testing.assert_allclose(c2.t, [0.0, 1.0])


@pytest.mark.parametrize("text, what", [
    ("time_s,speed_kmh\n0,0\n1,-2\n2,0\n", "negative speed"),
    ("time_s,speed_kmh\n0,0\n1,abc\n2,0\n", "non-numeric"),
    ("time_s,speed\n0,0\n1,2\n", "unit"),
    ("time_s,speed_kmh\n0,0\n0,2\n", "not increasing"),
    ("time_s,speed_kmh\n0,0\n", "at least 2"),
])
def test_bad_cycles(tmp_path, text, what):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(HevvalInputError, match=what):
        load_cycle(p)


def test_unknown_name():
    with pytest.raises(HevvalInputError, match="unknown cycle"):
        load_cycle("nosuchcycle")
