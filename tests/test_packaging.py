"""A wheel works on its own (issue 9 item 13): built from a copy of the sources, installed
into a fresh venv, started from a folder outside the checkout, it finds the default gates,
the reference bus and the drive cycles inside the package (importlib.resources)."""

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
    for name in ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md"):
        shutil.copy(ROOT / name, dst / name)
    shutil.copytree(ROOT / "hevval", dst / "hevval", ignore=shutil.ignore_patterns("__pycache__", "data"))
    from hevval.core.resources import SHIPPED

    for source in SHIPPED.values():
        shutil.copytree(ROOT / source, dst / source)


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

    for folder, source in SHIPPED.items():
        for f in (ROOT / source).rglob("*"):
            if f.is_file():
                assert f"hevval/data/{folder}/{f.relative_to(ROOT / source)}" in names
    assert "hevval/py.typed" in names
    assert not any(n.startswith("datasets/") for n in names)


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
