"""Validation results the report tests share (built once per session from the sample run).

* :func:`sample_result` -- the shipped CTCBC bench run (MCAP, 20 Hz) with the default gates, all passing,
  drivability attached as ``hevval validate`` will attach it;
* :func:`mixed_result` -- the same run without ``engine.fuel_rate`` and with gates some of
  which fail: one skipped check, failing and passing gates.
"""

from __future__ import annotations

import functools
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "datasets" / "bench" / "ctcbc_bench.mcap"

MIXED_GATES = """
on_skipped = "fail"
[default]
r2 = { min = 0.6 }
[amt_torque]
r2 = { min = 0.99 }
sdfe = { max = 50.0 }
[vehicle_speed]
slope = [0.99, 1.01]
"""


@functools.lru_cache(maxsize=None)
def sample_run():
    from hevval import ingest
    return ingest.read(SAMPLE)


def _validate(run, gates_text: str | None, tmp_name: str):
    import tempfile

    from hevval.validation.drivability_of_run import drivability_of_run
    from hevval.metrics.gates import load_gates
    from hevval.models.params import default_vehicle_dir, load_vehicle
    from hevval.validation.pipeline import DEFAULT_GATES, validate

    vehicle = load_vehicle(default_vehicle_dir())
    if gates_text is None:
        gates = load_gates(DEFAULT_GATES)
    else:
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / tmp_name
            p.write_text(gates_text)
            gates = load_gates(p)
    result = validate(run, vehicle, gates)
    result.extras["drivability"] = drivability_of_run(run)
    return result


@functools.lru_cache(maxsize=None)
def sample_result():
    return _validate(sample_run(), None, "default.toml")


@functools.lru_cache(maxsize=None)
def mixed_result(on_skipped: str = "fail"):
    run = sample_run()
    run = replace(run, data={k: v for k, v in run.data.items() if k != "engine.fuel_rate"},
                  kinds={k: v for k, v in run.kinds.items() if k != "engine.fuel_rate"})
    return _validate(run, MIXED_GATES.replace('"fail"', f'"{on_skipped}"'), "mixed.toml")


@functools.lru_cache(maxsize=None)
def compare_result():
    """The sample run (as A, "simulation") against a copy with a throttle 10 % high and a motor
    torque command 20 N m low (as B, the reference)."""
    from hevval.validation.compare import compare

    b = sample_run()
    a = b.with_channels({"engine.throttle": 1.1 * b["engine.throttle"],
                         "motor.torque_cmd": b["motor.torque_cmd"] - 20.0})
    return compare(a, b)
