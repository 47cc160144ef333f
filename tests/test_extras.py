"""Optional parts are extras (issue 9 item 14): a missing one is exit 2 naming the extra,
the core install runs the README's main command, and ``[test]`` pulls every extra."""

from __future__ import annotations

import subprocess
import sys
import tomllib

import pytest

from conftest import ROOT

BENCH = ROOT / "datasets" / "bench"


@pytest.fixture
def without(monkeypatch):
    def block(*modules):
        for m in modules:
            monkeypatch.setitem(sys.modules, m, None)  # import fails, find_spec answers None
    return block


def test_missing_rerun_extra_is_exit_2_naming_it(cli, without, tmp_path):
    without("rerun")
    code, _, err = cli("validate", BENCH / "ece15_bench.mcap", "-q", "--rrd", tmp_path / "r.rrd")
    assert code == 2 and "install hevval[rerun]" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r.rrd").exists()


def test_missing_mdf_extra_is_exit_2_naming_it(cli, without, tmp_path):
    without("asammdf")
    code, _, err = cli("validate", BENCH / "ctcbc_bench.mf4", "-q")
    assert code == 2 and "install hevval[mdf]" in err and len(err.strip().splitlines()) == 1
    code, _, err = cli("inspect", BENCH / "ctcbc_bench.mf4")
    assert code == 2 and "install hevval[mdf]" in err
    code, _, err = cli("emulate", "--cycle", "ece15", "-o", tmp_path / "e.mf4")
    assert code == 2 and "install hevval[mdf]" in err and not (tmp_path / "e.mf4").exists()


def test_core_install_runs_the_readme_main_command_without_any_extra():
    """The README's first command installs no extra; its validate must not need one."""
    readme = (ROOT / "README.md").read_text()
    assert "pip install -e . && hevval validate datasets/bench/ctcbc_bench.mcap" in readme
    script = ("import sys\nfor m in ('rerun', 'asammdf'): sys.modules[m] = None\n"
              "from hevval.cli import main\nmain(['validate', 'datasets/bench/ctcbc_bench.mcap', '-q'])\n")
    res = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_the_test_extra_pulls_every_extra_and_the_core_none():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras, core = meta["optional-dependencies"], " ".join(meta["dependencies"])
    assert "rerun-sdk" not in core and "asammdf" not in core
    assert "numba" in core  # the simulator has no pure-Python fallback
    assert any(x.startswith("rerun-sdk") for x in extras["rerun"])
    assert any(x.startswith("asammdf") for x in extras["mdf"])
    assert extras["all"] == ["hevval[rerun,mdf,dask]"] and "hevval[all]" in extras["test"]
    assert any(x.startswith("dask[distributed]") for x in extras["dask"])
    readme = (ROOT / "README.md").read_text()
    assert 'pip install -e ".[test]" && python -m pytest -q' in readme
