"""The one cache layer (hevval/sim/cache.py): one test per way a cache could go stale (issue 12)."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hevval.sim import cache
from hevval.core.errors import HevvalInputError
from hevval.models import default_vehicle_dir


@pytest.fixture
def cache_root(tmp_path, monkeypatch):
    """A private cache root, and numba's cache directory pointed away from the tree, so that
    ``clear`` here removes nothing the other tests have compiled."""
    from numba.core import config

    root = tmp_path / "cache"
    monkeypatch.setenv("HEVVAL_CACHE_DIR", str(root))
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "numba"))
    return root


@pytest.fixture
def bus_with_subfolder_map(tmp_path):
    """The reference bus with its fuel map moved into ``maps/``."""
    d = tmp_path / "bus"
    shutil.copytree(default_vehicle_dir(), d)
    (d / "maps").mkdir()
    (d / "engine_fuel_map.csv").rename(d / "maps" / "engine_fuel_map.csv")
    toml = d / "vehicle.toml"
    text = toml.read_text()
    assert '"engine_fuel_map.csv"' in text
    toml.write_text(text.replace('"engine_fuel_map.csv"', '"maps/engine_fuel_map.csv"'))
    return d


def _scale_fuel_map(path: Path, factor: float) -> None:
    import pandas as pd

    df = pd.read_csv(path)
    col = [c for c in df.columns if "fuel" in c.lower() or "kg" in c.lower() or "g_" in c.lower()]
    assert len(col) == 1, df.columns
    df[col[0]] = df[col[0]] * factor
    df.to_csv(path, index=False)


def test_key_hashes_a_map_in_a_subfolder(cache_root, bus_with_subfolder_map):
    """The issue's case: a fuel map in a subfolder scaled x1.3.  A warm cache must not hand
    back the old map, and it must refuse what an empty cache refuses (the ECMS tables no
    longer match the maps); with the tables regenerated, the new map is used."""
    from hevval.models import load_vehicle
    from hevval.sim.hcu.ecms import write_tables
    from hevval.sim.simulate import setup

    d = bus_with_subfolder_map
    fm0 = setup(str(d)).table("fm_z").copy()
    assert len(list(cache_root.glob("sim-setup-*.npz"))) == 1
    assert (d / "maps" / "engine_fuel_map.csv").resolve() in cache.vehicle_files(d)
    _scale_fuel_map(d / "maps" / "engine_fuel_map.csv", 1.3)
    with pytest.raises(HevvalInputError, match="ECMS tables do not match"):
        setup(str(d))  # warm cache: refused, as a cold one refuses it
    cache.clear()
    with pytest.raises(HevvalInputError, match="ECMS tables do not match"):
        setup(str(d))
    write_tables(load_vehicle(d))
    fm1 = setup(str(d)).table("fm_z")
    assert np.allclose(fm1, 1.3 * fm0, rtol=1e-6)


def test_key_hashes_a_file_outside_the_directory(cache_root, tmp_path):
    d = tmp_path / "veh" / "bus"
    shutil.copytree(default_vehicle_dir(), d)
    shared = tmp_path / "veh" / "shared"
    shared.mkdir()
    (d / "battery_pack.csv").rename(shared / "battery_pack.csv")
    toml = d / "vehicle.toml"
    toml.write_text(toml.read_text().replace('"battery_pack.csv"', '"../shared/battery_pack.csv"'))
    k0 = cache.setup_key(d)
    p = shared / "battery_pack.csv"
    p.write_text(p.read_text().replace("290.532", "290.533"))
    assert cache.setup_key(d) != k0


def test_key_follows_the_code_and_not_the_run_options(cache_root, monkeypatch):
    """Setup key: the simulator's and models' sources are in it; the run options are checked on
    every call, hit or not."""
    from hevval.sim.simulate import setup

    k0 = cache.setup_key(default_vehicle_dir())
    real = cache._hash_files

    def edited(h, files, root):
        real(h, files, root)
        if any(f.name == "params.py" for f in files):
            h.update(b"an edit of hevval/models/params.py")

    monkeypatch.setattr(cache, "_hash_files", edited)
    assert cache.setup_key(default_vehicle_dir()) != k0
    monkeypatch.setattr(cache, "_hash_files", real)
    setup()  # warm
    with pytest.raises(HevvalInputError, match="soc0"):
        setup(soc0=0.99)
    with pytest.raises(HevvalInputError, match="unstable"):
        setup(dt=0.5)


def test_compiled_tag_covers_aot_build_flags_versions(monkeypatch):
    from hevval.sim import _aot_build, _jit, aot

    srcs = cache.compiled_sources()
    for mod in (_aot_build, _jit, aot):
        assert Path(mod.__file__).resolve() in srcs
    assert aot.build_dir().name == cache.compiled_tag()
    t0 = cache.compiled_tag()
    cache.compiled_tag.cache_clear()
    monkeypatch.setenv("NUMBA_OPT", "0")
    try:
        assert cache.compiled_tag() != t0
    finally:
        cache.compiled_tag.cache_clear()
    monkeypatch.delenv("NUMBA_OPT")
    assert cache.compiled_tag() == t0


def test_jit_cache_under_numba_cache_dir_is_dropped_when_the_code_changes(tmp_path, monkeypatch):
    """With NUMBA_CACHE_DIR set, numba keeps the files there, not in the tree: the check must
    find them there and drop them when the tag changed (an edited plant), keep them otherwise."""
    from numba.core import config

    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "numba"))
    dirs = cache.jit_cache_dirs()
    assert dirs and all(str(d).startswith(str(tmp_path / "numba")) for d in dirs)
    d = dirs[0]
    d.mkdir(parents=True, exist_ok=True)
    ours = d / "plant.engine_torque-68.py311.nbi"
    other = d / "someone_else.f-1.py311.nbi"
    ours.write_text("x")
    other.write_text("x")
    cache.check_jit_cache()  # no stamp yet: unknown provenance, dropped
    assert not ours.exists() and other.exists()
    ours.write_text("x")
    cache.check_jit_cache()  # stamped with the current tag: kept
    assert ours.exists()
    monkeypatch.setattr(cache, "compiled_tag", lambda: "an-edited-plant")
    cache.check_jit_cache()
    assert not ours.exists() and other.exists()


def test_fresh_process_honours_numba_cache_dir(tmp_path):
    """End to end in a fresh process: importing the compiled path stamps NUMBA_CACHE_DIR."""
    import os

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "nc")}
    subprocess.run([sys.executable, "-c", "import hevval.sim._jit"], check=True, env=env, timeout=300)
    stamps = list((tmp_path / "nc").rglob(cache._STAMP))
    assert stamps and stamps[0].read_text().strip() == cache.compiled_tag()


def test_cli_info_and_clear(cache_root, cli):
    from hevval.sim.simulate import setup

    setup()
    code, out, _ = cli("cache", "info")
    assert code == 0 and str(cache_root) in out and "vehicle setups 1" in out
    code, out, _ = cli("cache", "clear")
    assert code == 0 and "removed 1 setup(s)" in out
    assert not list(cache_root.glob("sim-setup-*.npz"))
    code, out, _ = cli("cache", "info", "--json")
    assert code == 0 and '"count": 0' in out


def _other_version(monkeypatch, what):
    """Pretend an upgraded numba, llvmlite or numpy, or another Python build."""
    if what == "python":
        monkeypatch.setattr(cache.sys, "version", cache.sys.version + " (another build)")
        return
    real = cache._version
    monkeypatch.setattr(cache, "_version", lambda d: real(d) + ".post99" if d == what else real(d))


@pytest.mark.parametrize("what", ["numba", "llvmlite", "numpy", "python"])
def test_compiled_tag_follows_each_version(monkeypatch, what):
    """Another numba, llvmlite, numpy or Python build gets new compiled code, not the old cache."""
    t0 = cache.compiled_tag()
    _other_version(monkeypatch, what)
    cache.compiled_tag.cache_clear()
    try:
        assert cache.compiled_tag() != t0
    finally:
        monkeypatch.undo()
        cache.compiled_tag.cache_clear()
    assert cache.compiled_tag() == t0
