"""Where the shipped data live: the default gates, the reference bus and the drive cycles.

An installed wheel carries them inside the package (``hevval/data/``, copied there by
the build hook in ``setup.py``) and they are found through :mod:`importlib.resources`;
a checkout (or an editable install) reads them from ``datasets/`` beside the package.
The package copy is preferred, so an installed hevval never depends on the folder it is
started from.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

#: data folder inside the package -> its source in the checkout (the build hook copies these)
SHIPPED = {
    "gates": "datasets/gates",
    "vehicles/reference_bus": "datasets/vehicles/reference_bus",
    "cycles": "datasets/cycles",
}
_CHECKOUT = Path(__file__).resolve().parents[2]


def _shipped(folder: str, *name: str) -> Path:
    packaged = files("hevval").joinpath("data", *folder.split("/"), *name)
    if packaged.is_file() or packaged.is_dir():
        return Path(str(packaged))
    return _CHECKOUT.joinpath(SHIPPED[folder], *name)


def default_gates() -> Path:
    """The shipped gate file (the paper's Table 3 bounds, ``datasets/gates/default.toml``)."""
    return _shipped("gates", "default.toml")


def reference_vehicle_dir() -> Path:
    """The reference 15 t parallel hybrid bus (``datasets/vehicles/reference_bus``)."""
    return _shipped("vehicles/reference_bus")


def cycles_dir() -> Path:
    """The shipped drive cycles (``datasets/cycles``)."""
    return _shipped("cycles")
