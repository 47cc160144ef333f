"""Build hook: a wheel carries the shipped data (default gates, reference bus, drive
cycles, the bench sample of ``hevval example``, the data's provenance notes) inside the package
as ``hevval/data/``, where :mod:`hevval.core.resources` finds them through importlib.resources.
Everything else is declared in pyproject.toml (LICENSE goes into the wheel's metadata)."""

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
    "bench": "datasets/bench",
}
ONLY = {"bench": ("ctcbc_bench.mcap", "ctcbc_bench.log.gz", "ctcbc_bench.dbc", "ctcbc_bench.toml")}
NOTES = {"README.md": "datasets/README.md"}


class BuildPyWithData(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads datasets/ from the checkout
        data = Path(self.build_lib, "hevval", "data")
        for folder, source in SHIPPED.items():
            if folder in ONLY:
                (data / folder).mkdir(parents=True, exist_ok=True)
                for name in ONLY[folder]:
                    shutil.copyfile(ROOT / source / name, data / folder / name)
            else:
                shutil.copytree(ROOT / source, data / folder, dirs_exist_ok=True)
        for name, source in NOTES.items():
            shutil.copyfile(ROOT / source, data / name)


setup(cmdclass={"build_py": BuildPyWithData})
