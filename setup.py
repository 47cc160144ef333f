"""Build hook: a wheel carries the shipped data (default gates, reference bus, drive
cycles) inside the package as ``hevval/data/``, where :mod:`hevval.core.resources` finds them
through importlib.resources.  Everything else is declared in pyproject.toml."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
# keep in step with hevval.core.resources.SHIPPED (tests/test_packaging.py checks the wheel)
SHIPPED = {
    "gates": "datasets/gates",
    "vehicles/reference_bus": "datasets/vehicles/reference_bus",
    "cycles": "datasets/cycles",
}


class BuildPyWithData(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads datasets/ from the checkout
        for folder, source in SHIPPED.items():
            shutil.copytree(ROOT / source, Path(self.build_lib, "hevval", "data", folder), dirs_exist_ok=True)


setup(cmdclass={"build_py": BuildPyWithData})
