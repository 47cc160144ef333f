import os
import sys
from pathlib import Path

import numpy as np
import pytest

# tests import their helpers (_cangen, conftest) by module name
sys.path.insert(0, os.path.dirname(__file__))

ROOT = Path(__file__).resolve().parents[1]


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """A test marked ``must_run_in_ci`` that skips fails when ``CI`` is set: what it checks
    (the gates against the paper's own text) must not go unchecked where CI says it ran."""
    outcome = yield
    rep = outcome.get_result()
    if rep.skipped and item.get_closest_marker("must_run_in_ci") and os.environ.get("CI", "") not in ("", "0", "false"):
        rep.outcome = "failed"
        rep.longrepr = f"{item.nodeid} skipped under CI=true, which must not happen: {rep.longrepr}"
DATA = ROOT / "tests" / "data"
SAMPLE = ROOT / "datasets" / "bench" / "ctcbc_bench.mcap"
SAMPLE_CSV = ROOT / "datasets" / "bench" / "ctcbc_bench.csv.gz"


@pytest.fixture(scope="session")
def vehicle():
    from hevval.models.params import default_vehicle_dir, load_vehicle

    return load_vehicle(default_vehicle_dir())


@pytest.fixture(scope="session")
def sample_run():
    from hevval import ingest
    return ingest.read(SAMPLE)


@pytest.fixture
def cli():
    """Invoke the hevval CLI in-process; returns (exit_code, stdout, stderr)."""
    from typer.testing import CliRunner

    from hevval.cli import app

    runner = CliRunner()

    def invoke(*args):
        r = runner.invoke(app, [str(a) for a in args])
        if r.exception is not None and not isinstance(r.exception, SystemExit):
            raise r.exception
        return r.exit_code, r.stdout, r.stderr

    return invoke


def small_run(n=400, rate=20.0, seed=0):
    """A short run with every channel the checks need, made from the models."""
    from hevval.core.run import Run

    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    return Run.from_arrays(t, {
        "battery.current": 20 * np.sin(t) + rng.normal(0, 1, n),
        "battery.voltage": 336 + 3 * np.sin(t),
        "battery.soc": np.full(n, 0.6),
    })
