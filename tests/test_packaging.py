"""A wheel works on its own (issue 9 item 13, issue 24 item 4): built from a copy of the sources,
installed into a fresh venv, started from a folder outside the checkout, it finds the default
gates, the reference bus and the drive cycles inside the package (importlib.resources), writes the
bench sample with ``hevval example`` and validates it from that folder, carries LICENSE and the
data's provenance notes, and writes nothing into its own package."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT

pytestmark = pytest.mark.slow


def _sources(dst: Path) -> None:
    """What a build reads, copied so that the build leaves nothing in the checkout."""
    for name in ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, dst / name)
    shutil.copytree(ROOT / "hevval", dst / "hevval", ignore=shutil.ignore_patterns("__pycache__", "data"))
    from hevval.core.resources import SHIPPED

    from hevval.core.resources import NOTES

    for source in SHIPPED.values():
        shutil.copytree(ROOT / source, dst / source)
    for source in NOTES.values():
        shutil.copyfile(ROOT / source, dst / source)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    base = tmp_path_factory.mktemp("wheel")
    src, dist, venv = base / "src", base / "dist", base / "venv"
    src.mkdir()
    _sources(src)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "--no-index",
                    "-w", str(dist), str(src)], check=True, capture_output=True)
    wheel = next(dist.glob("hevval-*.whl"))
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    # the dependencies of this interpreter, reused rather than downloaded (placed after the venv's own)
    py = venv / "bin" / "python"
    site_dir = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                   check=True, capture_output=True, text=True).stdout.strip())
    deps = [p for p in sys.path if p.endswith("site-packages") and Path(p).is_dir()]
    (site_dir / "zz_reuse_deps.pth").write_text("\n".join(deps) + "\n")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--target",
                    str(site_dir), str(wheel)], check=True, capture_output=True)
    return wheel, venv


def test_wheel_holds_the_shipped_data_and_py_typed(installed):
    wheel, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    from hevval.core.resources import SHIPPED

    from hevval.core.resources import ONLY

    for folder, source in SHIPPED.items():
        for f in (ROOT / source).rglob("*"):
            if f.is_file():
                shipped = folder not in ONLY or f.name in ONLY[folder]
                assert (f"hevval/data/{folder}/{f.relative_to(ROOT / source)}" in names) == shipped, f
    assert "hevval/py.typed" in names
    assert not any(n.startswith("datasets/") for n in names)
    # the licence and the data's provenance notes travel with the wheel
    z = zipfile.ZipFile(wheel)
    licences = [n for n in names if n.endswith("/LICENSE") and ".dist-info/" in n]
    assert licences and z.read(licences[0]) == (ROOT / "LICENSE").read_bytes()
    assert z.read("hevval/data/README.md") == (ROOT / "datasets" / "README.md").read_bytes()


def test_installed_wheel_validates_from_outside_the_checkout(installed, tmp_path):
    _, venv = installed
    run = tmp_path / "run.mcap"
    shutil.copyfile(ROOT / "datasets" / "bench" / "ece15_bench.mcap", run)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    env["PATH"] = f"{venv / 'bin'}:{env.get('PATH', '')}"
    where = subprocess.run([str(venv / "bin" / "python"), "-c",
                            "import hevval, hevval.core.resources as r; print(hevval.__file__); "
                            "print(r.default_gates()); print(r.reference_vehicle_dir()); print(r.cycles_dir())"],
                           cwd=tmp_path, env=env, check=True, capture_output=True, text=True).stdout.split()
    assert all(p.startswith(str(venv)) for p in where), where
    res = subprocess.run([str(venv / "bin" / "python"), "-m", "hevval", "validate", "run.mcap", "-q",
                          "--json", "out.json"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    doc = json.loads((tmp_path / "out.json").read_text())
    assert doc["gates_source"].startswith(str(venv)), doc["gates_source"]
    assert doc["passed"] and doc["vehicle"]["path"].startswith(str(venv))
    res = subprocess.run([str(venv / "bin" / "python"), "-m", "hevval", "cycles"], cwd=tmp_path, env=env,
                         capture_output=True, text=True)
    assert res.returncode == 0 and "ctcbc" in res.stdout, res.stderr


def _env(venv):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    env["PATH"] = f"{venv / 'bin'}:{env.get('PATH', '')}"
    return env


def test_installed_wheel_writes_the_example_and_validates_it_from_that_folder(installed, tmp_path):
    # the acceptance of issue 24: hevval example demo && cd demo && hevval validate ctcbc_bench.mcap
    _, venv = installed
    env = _env(venv)
    hevval = [str(venv / "bin" / "python"), "-m", "hevval"]  # the console script needs a full pip install
    res = subprocess.run([*hevval, "example", "demo"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    demo = tmp_path / "demo"
    from hevval.scaffold.example import FILES

    for name in FILES:  # byte for byte what the checkout ships, whatever datasets/bench holds
        assert (demo / name).read_bytes() == (ROOT / "datasets" / "bench" / name).read_bytes(), name
    res = subprocess.run([*hevval, "validate", "ctcbc_bench.mcap", "-q", "--json", "v.json"], cwd=demo, env=env,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert json.loads((demo / "v.json").read_text())["passed"]
    res = subprocess.run([*hevval, "validate", "ctcbc_bench.log.gz", "--mapping", "ctcbc_bench.toml", "-q"], cwd=demo,
                         env=env, capture_output=True, text=True)
    assert res.returncode in (0, 1), res.stderr  # the raw CAN log reads through its mapping (verdict aside)
    # a second example into the same folder replaces nothing
    before = {p.name: p.read_bytes() for p in demo.iterdir()}
    res = subprocess.run([*hevval, "example", "demo"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert res.returncode == 2 and "already exists" in res.stderr
    assert {p.name: p.read_bytes() for p in demo.iterdir()} == before


def test_installed_wheel_writes_nothing_into_its_package(installed, tmp_path):
    _, venv = installed
    env = _env(venv)
    hevval = [str(venv / "bin" / "python"), "-m", "hevval"]  # the console script needs a full pip install
    pkg = Path(subprocess.run([str(venv / "bin" / "python"), "-c", "import hevval, os; print(os.path.dirname(hevval.__file__))"],
                              env=env, cwd=tmp_path, check=True, capture_output=True, text=True).stdout.strip())
    before = sorted((p.relative_to(pkg), p.stat().st_mtime_ns) for p in pkg.rglob("*") if p.is_file()
                    and "__pycache__" not in p.parts)
    res = subprocess.run([*hevval, "ecms-tables"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert res.returncode == 2 and "inside the installed hevval package" in res.stderr, res.stderr
    res = subprocess.run([*hevval, "ecms-tables", "-o", "tables.csv"], cwd=tmp_path, env=env, capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "tables.csv").read_text().startswith("# explicit WL-ECMS tables")
    after = sorted((p.relative_to(pkg), p.stat().st_mtime_ns) for p in pkg.rglob("*") if p.is_file()
                   and "__pycache__" not in p.parts)
    assert after == before
