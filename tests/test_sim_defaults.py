"""vehicle.toml is the single source of the simulator's defaults (issue 12, item 2).

The keys are read from the code (every ``_num``/``_flag``/``_lines`` call of
:mod:`hevval.sim.simulate`), so a key added to the code without a value in the
reference bus's file fails here, and the code has no default values of its own.
"""

import ast
import inspect
import shutil
import tomllib

import numpy as np

from hevval.models import default_vehicle_dir
from hevval.sim import simulate as sim
from hevval.sim.simulate import setup

READERS = ("_num", "_flag", "_lines", "_text")


def _keys_in_the_code():
    keys = set()
    for node in ast.walk(ast.parse(inspect.getsource(sim))):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) in READERS:
            sec, key = node.args[1], node.args[2]
            assert isinstance(sec, ast.Constant) and isinstance(key, ast.Constant), ast.dump(node)
            keys.add((sec.value, key.value))
    return keys


def test_every_key_the_code_reads_is_in_the_reference_file():
    doc = tomllib.loads((default_vehicle_dir() / "vehicle.toml").read_text())
    keys = _keys_in_the_code()
    assert len(keys) >= 40  # the 40 of today: a reader renamed away would leave the test empty
    missing = [f"[{s}] {k}" for s, k in sorted(keys) if k not in doc.get(s, {})]
    assert missing == []


def test_the_readers_take_no_default():
    for name in READERS:
        params = inspect.signature(getattr(sim, name)).parameters
        assert "default" not in params, name


def test_a_vehicle_without_simulator_sections_gets_the_reference_values(tmp_path):
    d = tmp_path / "bus"
    shutil.copytree(default_vehicle_dir(), d)
    toml = d / "vehicle.toml"
    text = toml.read_text()
    a, b = text.index("[plant]"), text.index("[ems]")
    toml.write_text(text[:a] + text[b:])
    assert "[hcu]" not in toml.read_text()
    ref, got = setup(), setup(str(d))
    assert np.array_equal(ref.P, got.P)
    for x, y in zip(ref.arrays, got.arrays):
        assert np.array_equal(x, y)
