"""Mutation testing of hevval's pure core with mutmut 3 (a developer tool, not a dependency).

    pip install "mutmut>=3.10,<4"
    python scripts/mutation.py fit            # one module (keys: see MODULES)
    python scripts/mutation.py all            # every module, one after the other
    python scripts/mutation.py fit --show     # also print the diff of every survivor

Each module is mutated in a scratch copy of the tree (``$TMPDIR/hevval-mutation/KEY``,
where mutmut makes its ``mutants/``), so the work tree stays clean, and only the
test files that exercise that module run (mutmut then picks, per mutant, the tests
that reach the mutated function).  Prints mutants / killed / survived per module;
docs/testing.md lists the figures and which survivors are equivalent.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: key -> (module file, test files that exercise it)
MODULES = {
    "fit": ("hevval/metrics/fit.py", ["tests/test_fit_metrics.py", "tests/test_mutation_kills_fit.py"]),
    "gates": ("hevval/metrics/gates.py", ["tests/test_checks.py", "tests/test_validate_cli.py",
                                          "tests/test_partial_validation.py", "tests/test_mutation_kills_gates.py"]),
    "energy": ("hevval/metrics/energy.py", ["tests/test_compare.py", "tests/test_mutation_kills_energy.py"]),
    "drivability": ("hevval/metrics/drivability.py",
                    ["tests/test_drivability.py", "tests/test_mutation_kills_drivability.py"]),
    "initial": ("hevval/validation/initial.py", ["tests/test_partial_validation.py", "tests/test_time_base.py",
                                      "tests/test_mutation_kills_initial.py"]),
    "checks": ("hevval/validation/checks.py", ["tests/test_checks.py", "tests/test_partial_validation.py",
                                    "tests/test_mutation_kills_checks.py"]),
    "validate": ("hevval/validation/pipeline.py", ["tests/test_checks.py", "tests/test_partial_validation.py",
                                        "tests/test_mutation_kills_checks.py"]),
    "battery": ("hevval/models/battery.py", ["tests/test_models.py", "tests/test_mutation_kills_models.py"]),
    "vehicle": ("hevval/models/vehicle.py", ["tests/test_models.py", "tests/test_mutation_kills_models.py"]),
}

# mutmut's exit codes of a mutant's test run -> status (as in mutmut.__main__)
KILLED = {1, 3, -24, 36, 152, 255, -11, -9, 37}  # failed, timed out, crashed or caught by type check
SURVIVED, NO_TESTS = {0}, {33}


def _toml_list(items) -> str:
    return "[" + ", ".join(json.dumps(str(i)) for i in items) + "]"


def prepare(key: str) -> Path:
    module, tests = MODULES[key]
    tests = [t for t in tests if (ROOT / t).exists()]
    scratch = Path(tempfile.gettempdir()) / "hevval-mutation" / key
    shutil.rmtree(scratch, ignore_errors=True)
    scratch.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".hypothesis")
    for d in ("hevval", "tests", "datasets"):
        shutil.copytree(ROOT / d, scratch / d, ignore=ignore, symlinks=True)
    config = (
        "\n[tool.mutmut]\n"
        'source_paths = ["hevval"]\n'
        f"only_mutate = {_toml_list([module])}\n"
        'also_copy = ["datasets"]\n'
        f"pytest_add_cli_args_test_selection = {_toml_list(tests)}\n"
        'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q", "-x"]\n'
    )
    (scratch / "pyproject.toml").write_text((ROOT / "pyproject.toml").read_text() + config)
    return scratch


def counts(scratch: Path, module: str) -> dict:
    meta = json.loads((scratch / "mutants" / (module + ".meta")).read_text())
    codes = meta["exit_code_by_key"]
    out = {"mutants": len(codes), "killed": 0, "survived": [], "no_tests": [], "other": []}
    for name, code in sorted(codes.items()):
        if code in KILLED:
            out["killed"] += 1
        elif code in SURVIVED:
            out["survived"].append(name)
        elif code in NO_TESTS:
            out["no_tests"].append(name)
        else:
            out["other"].append((name, code))
    return out


def run(key: str, show: bool) -> dict:
    module = MODULES[key][0]
    scratch = prepare(key)
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", "2"], cwd=scratch, env=env,
                   check=False, stdout=subprocess.DEVNULL)
    c = counts(scratch, module)
    print(f"{module}: {c['mutants']} mutants, {c['killed']} killed, {len(c['survived'])} survived, "
          f"{len(c['no_tests'])} not reached by a test, {len(c['other'])} other {c['other'] or ''}")
    for name in c["survived"] + c["no_tests"]:
        if show:
            print("  ", name)
            diff = subprocess.run([sys.executable, "-m", "mutmut", "show", name], cwd=scratch, env=env,
                                  capture_output=True, text=True).stdout
            print("\n".join("      " + line for line in diff.splitlines() if line[:1] in "+-@"))
    return c


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("module", choices=[*MODULES, "all"])
    p.add_argument("--show", action="store_true", help="print the diff of every surviving mutant")
    a = p.parse_args()
    for key in MODULES if a.module == "all" else [a.module]:
        run(key, a.show)


if __name__ == "__main__":
    main()
