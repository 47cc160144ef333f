"""The ahead-of-time compiled loop (hevval.sim.aot) against numba's JIT."""

import os
import subprocess
import sys

import numpy as np
import pytest

from hevval.sim import aot
from hevval.sim.layout import TABLE_NDIM
from hevval.sim.simulate import _run_compiled, loop_function, setup, simulate


@pytest.fixture(scope="module")
def compiled():
    fn = aot.run_loop()
    if fn is None:
        why = (aot.build_dir() / "build-failed.txt")
        reason = why.read_text().strip() if why.exists() else "disabled or no C compiler"
        if os.environ.get("CI"):  # CI has a compiler: not having the module there is a failure
            pytest.fail(f"the ahead-of-time loop could not be built: {reason}")
        pytest.skip(f"no ahead-of-time loop here: {reason}")
    return fn


def test_signature_matches_the_setup_tables():
    assert TABLE_NDIM == tuple(a.ndim for a in setup().arrays)


def test_single_runs_use_it_and_threads_keep_the_jit(compiled):
    from hevval.sim.loop import run_loop

    assert loop_function() is compiled
    assert loop_function(threads=True) is run_loop


@pytest.mark.parametrize("cycle", ["ece15", "ctcbc"])
def test_it_is_the_jit(compiled, cycle):
    """The module is compiled with the loop's own options (fastmath, error_model="numpy", no
    NRT: ``_aot_build.loop_flags``) for the same CPU: the channels are the JIT's to 1e-12
    relative, the accumulators to the bit.  Compiled with pycc's default flags instead (no
    fastmath), the accumulators differ, so this holds the flags."""
    from hevval.sim.cycles import load_cycle

    st, cyc = setup(), load_cycle(cycle)
    rec_a, s_a = _run_compiled(st, cyc, 1)
    rec_j, s_j = _run_compiled(st, cyc, 1, threads=True)
    assert rec_a.shape == rec_j.shape
    scale = np.maximum(np.abs(rec_j).max(axis=0), 1.0)
    assert np.max(np.abs(rec_a - rec_j) / scale) < 1e-12
    assert np.array_equal(s_a, s_j)


def test_a_fresh_process_runs_without_numba(compiled):
    code = ("import sys\nfrom hevval.sim.simulate import simulate\n"
            "r = simulate('ece15', mu=2.6)\nprint('numba' in sys.modules, r.summary.fuel_kg)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ}).stdout.split()
    assert out[0] == "False"
    assert float(out[1]) == pytest.approx(simulate("ece15", mu=2.6).summary.fuel_kg, rel=1e-12)


def test_disabled_by_environment(compiled, monkeypatch):
    from hevval.sim.loop import run_loop

    monkeypatch.setenv("HEVVAL_AOT", "0")
    assert aot.run_loop() is None and loop_function() is run_loop


def test_a_failed_build_is_remembered_and_the_jit_runs(tmp_path, monkeypatch):
    from hevval.sim.loop import run_loop

    monkeypatch.setenv("HEVVAL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(aot, "_loaded", {})
    calls = []

    def failing(target=None, timeout=600.0):
        calls.append(target)
        return False, "cc: not found"

    monkeypatch.setattr(aot, "build", failing)
    assert loop_function() is run_loop
    assert (aot.build_dir() / "build-failed.txt").read_text().strip() == "cc: not found"
    monkeypatch.setattr(aot, "_loaded", {})
    assert aot.run_loop() is None and len(calls) == 1  # not tried again for these sources


def test_pending_says_when_a_build_is_due(tmp_path, monkeypatch):
    monkeypatch.setenv("HEVVAL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(aot, "_loaded", {})
    monkeypatch.setattr(aot, "_compiler", lambda: sys.executable)  # a compiler "exists"
    assert aot.pending()
    monkeypatch.setenv("HEVVAL_AOT", "0")
    assert not aot.pending()
    monkeypatch.delenv("HEVVAL_AOT")
    aot.build_dir().mkdir(parents=True)
    (aot.build_dir() / "build-failed.txt").write_text("no compiler\n")
    assert not aot.pending()


def test_simulate_announces_the_one_time_build(tmp_path, monkeypatch):
    """The first simulation on a machine takes about 15 s: the command says why, on stderr."""
    from typer.testing import CliRunner

    from hevval.cli import app

    monkeypatch.setattr(aot, "pending", lambda: True)
    res = CliRunner().invoke(app, ["simulate", "--cycle", "ece15", "--mu", "2.6", "-o", str(tmp_path / "s.csv")])
    assert res.exit_code == 0, res.output
    assert "compiling the simulator for this machine once" in res.output
