"""Where the shipped data live: the default gates, the reference bus, the drive cycles and the
bench sample of ``hevval example``.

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
    "bench": "datasets/bench",
}
#: of each shipped folder only these files, where not all (the bench sample: what ``hevval example`` writes)
ONLY = {"bench": ("ctcbc_bench.mcap", "ctcbc_bench.log.gz", "ctcbc_bench.dbc", "ctcbc_bench.toml")}
#: single files shipped as ``hevval/data/<name>``: the data's provenance and licence notes
NOTES = {"README.md": "datasets/README.md"}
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


def bench_sample_dir() -> Path:
    """The bench sample ``hevval example`` copies (:data:`ONLY` ``["bench"]`` of ``datasets/bench``)."""
    return _shipped("bench")


def provenance_notes() -> Path:
    """Where the shipped data come from and under which terms (``datasets/README.md``)."""
    packaged = files("hevval").joinpath("data", "README.md")
    return Path(str(packaged)) if packaged.is_file() else _CHECKOUT / NOTES["README.md"]


def inside_installed_package(path) -> bool:
    """Whether ``path`` lies inside an installed (non-editable) hevval package, where nothing
    may be written: the data there belong to the installation, not to the user."""
    import hevval

    pkg = Path(hevval.__file__).resolve().parent
    if not (pkg / "data").is_dir():  # a checkout or an editable install: the data are in datasets/
        return False
    try:
        Path(path).resolve().relative_to(pkg)
    except ValueError:
        return False
    return True
