"""The one cache layer of hevval: where cached things live and what their keys hash.

Three caches, one key discipline -- a key hashes everything that can change what
is cached, so an entry can never be stale, only unused:

* **vehicle setups** (``sim-setup-<key>.npz``): the parsed parameter vector and
  tables of a vehicle directory.  The key hashes every file the vehicle's
  ``vehicle.toml`` names, wherever it lies (subfolders, ``../shared/maps``), the
  toml itself, the reference bus's toml (the defaults of keys a vehicle leaves
  out), and the sources of :mod:`hevval.sim` and :mod:`hevval.models`
  (the code that reads and checks them).  Every consistency check of a vehicle
  (map shapes, ECMS tables against the maps) is a function of exactly these
  inputs, so a hit stands for a vehicle that passed them; the run-option checks
  (initial SOC, step) run on every call, hit or not.
* **the ahead-of-time loop** (``aot/<tag>/``) and **numba's JIT cache**: keyed by
  :func:`compiled_tag` -- every source under ``hevval/sim`` but the Python-side
  ones (:data:`PYTHON_SIDE`) (including
  ``_aot_build.py`` and the compile options in ``_jit.py``) and
  ``hevval/models/maps.py``, the numba code-generation settings from the
  environment (``NUMBA_OPT``, ``NUMBA_CPU_NAME``, ...), the numba, llvmlite,
  numpy and Python versions and the CPU.  numba validates its cache files against
  their own source file only; :func:`check_jit_cache` drops hevval's files from
  numba's cache directory -- ``$NUMBA_CACHE_DIR`` when set, else the package's
  ``__pycache__`` -- when the tag changed.

The cache root is ``$HEVVAL_CACHE_DIR`` or ``~/.cache/hevval``.  ``hevval cache
info`` lists it, ``hevval cache clear`` empties it (and hevval's JIT files).
Nothing here imports numba: a process on the ahead-of-time path stays without it.
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import shutil
import sys
from pathlib import Path

_PKG = Path(__file__).resolve().parents[1]
_SIM = _PKG / "sim"
#: environment variables that change the machine code numba makes
NUMBA_CODEGEN_ENV = ("NUMBA_OPT", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "NUMBA_BOUNDSCHECK",
                     "NUMBA_FASTMATH", "NUMBA_LOOP_VECTORIZE", "NUMBA_SLP_VECTORIZE")
_STAMP = "hevval-jit-tag.txt"


def cache_dir() -> Path:
    """The cache root: ``$HEVVAL_CACHE_DIR`` or ``~/.cache/hevval``."""
    return Path(os.environ.get("HEVVAL_CACHE_DIR") or Path.home() / ".cache" / "hevval")


def _hash_files(h, files, root: Path) -> None:
    for f in files:
        try:
            name = str(f.relative_to(root))
        except ValueError:
            name = str(f)
        h.update(name.encode() + b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")


#: modules of hevval/sim that run in Python only and hand the loop nothing but data (the
#: setup key covers them); every other module there is taken as part of the compiled code,
#: so a new compiled module is covered without editing a list
PYTHON_SIDE = ("simulate.py", "batch.py", "cycles.py", "cache.py", "hcu/ecms.py", "hcu/registry.py")


def compiled_sources() -> list[Path]:
    """Every source the compiled loop is made from, plus the model interpolation its twins share."""
    skip = {_SIM / n for n in PYTHON_SIDE}
    return sorted(p for p in _SIM.rglob("*.py") if p not in skip) + [_PKG / "models" / "maps.py"]


def code_fingerprint() -> str:
    """Digest of :func:`compiled_sources` (the JIT's own source check cannot see callees)."""
    h = hashlib.sha256()
    _hash_files(h, compiled_sources(), _PKG)
    return h.hexdigest()


def _version(dist: str) -> str:
    try:
        from importlib.metadata import version

        return version(dist)
    except Exception:  # noqa: BLE001 - an unusual install: still one key per source version
        return "unknown"


def cpu_tag() -> str:
    """The machine and its instruction-set extensions (code is compiled for the host CPU)."""
    ident = platform.machine() + platform.processor()
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith(("model name", "flags", "Features")):
                    ident += line
                if line.strip() == "":
                    break  # the first processor describes them all
    except OSError:
        pass
    return platform.machine() + "-" + hashlib.sha1(ident.encode()).hexdigest()[:8]


@functools.lru_cache(maxsize=None)
def compiled_tag() -> str:
    """Key of compiled code: sources, codegen settings, numba/llvmlite/numpy/Python versions,
    CPU.  Once per process (hashing the sources each simulation cost 2 % of a cycle)."""
    h = hashlib.sha256(code_fingerprint().encode())
    for k in NUMBA_CODEGEN_ENV:
        h.update(f"{k}={os.environ.get(k, '')}\n".encode())
    for dist in ("numba", "llvmlite", "numpy"):
        h.update(f"{dist}={_version(dist)}\n".encode())
    h.update(sys.version.encode())
    return f"{h.hexdigest()[:16]}-numba{_version('numba')}-{sys.implementation.cache_tag}-{cpu_tag()}"


# -- vehicle setups ----------------------------------------------------------------------

def vehicle_files(directory: Path) -> list[Path] | None:
    """``vehicle.toml`` and every existing file a string in it names (relative to the
    directory, wherever it resolves), plus the default ECMS tables file; None without a
    readable ``vehicle.toml`` (the loader then reports the problem, uncached)."""
    import tomllib

    toml = directory / "vehicle.toml"
    try:
        doc = tomllib.loads(toml.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    found = {toml.resolve()}

    def walk(node):
        if isinstance(node, dict):
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)
        elif isinstance(node, str) and node and len(node) < 4096 and "\n" not in node:
            try:
                p = (directory / node).resolve()
                if p.is_file():
                    found.add(p)
            except (OSError, ValueError):
                pass

    walk(doc)
    # keys a vehicle leaves out come from the reference bus's file (hevval.sim.simulate._value)
    from hevval.models.params import default_vehicle_dir

    found.add((default_vehicle_dir() / "vehicle.toml").resolve())
    default_tables = directory / "ecms_tables.csv"
    if default_tables.is_file():
        found.add(default_tables.resolve())
    return sorted(found)


def setup_key(directory: Path) -> str | None:
    """Key of a vehicle directory's setup, or None when it cannot be cached."""
    files = vehicle_files(directory)
    if files is None:
        return None
    h = hashlib.sha256(b"setup-3\0")
    _hash_files(h, sorted(_SIM.rglob("*.py")) + sorted((_PKG / "models").rglob("*.py")), _PKG)
    _hash_files(h, files, directory.resolve())
    return h.hexdigest()[:32]


def setup_path(directory: Path) -> Path | None:
    key = setup_key(directory)
    return cache_dir() / f"sim-setup-{key}.npz" if key else None


# -- numba's JIT cache -------------------------------------------------------------------

def _probe():  # a function to ask numba's cache locators about (they need one)
    return None


def jit_cache_dirs() -> list[Path]:
    """Where numba keeps (or would keep) the cache files of hevval's compiled modules:
    under ``$NUMBA_CACHE_DIR`` when set, else beside the sources, as numba decides."""
    try:
        from numba.core import config
        from numba.core.caching import CacheImpl
    except ImportError:  # no numba: nothing of ours in its cache
        return []
    del config
    dirs = []
    for d in sorted({p.parent for p in _SIM.rglob("*.py")}):
        src = str(next(iter(sorted(d.glob("*.py")))))
        for cls in CacheImpl._locator_classes:
            loc = cls.from_function(_probe, src)
            if loc is not None:
                dirs.append(Path(loc.get_cache_path()))
                break
    return dirs


def _our_jit_files(d: Path) -> list[Path]:
    """hevval's cache files in a numba cache directory: named after our modules."""
    if not d.is_dir():
        return []
    mods = {p.stem for p in _SIM.rglob("*.py")}
    return [f for f in d.iterdir() if f.suffix in (".nbi", ".nbc") and f.name.split(".", 1)[0] in mods]


def check_jit_cache() -> None:
    """Drop hevval's JIT cache files wherever numba keeps them when :func:`compiled_tag`
    changed since they were written (a stamp beside them records it).  Called when the
    compiled loop is first imported, before numba loads anything from its cache."""
    tag = compiled_tag()
    for d in jit_cache_dirs():
        stamp = d / _STAMP
        try:
            if stamp.exists() and stamp.read_text().strip() == tag:
                continue
            for f in _our_jit_files(d):
                f.unlink(missing_ok=True)
            d.mkdir(parents=True, exist_ok=True)
            stamp.write_text(tag + "\n")
        except OSError:
            pass  # a read-only install: its sources do not change either


# -- info / clear ------------------------------------------------------------------------

def _size(paths) -> int:
    total = 0
    for p in paths:
        try:
            total += p.stat().st_size if p.is_file() else sum(f.stat().st_size for f in p.rglob("*") if f.is_file())
        except OSError:
            pass
    return total


def info() -> dict:
    """What the caches hold: paths, entry counts, bytes, and the current compiled tag."""
    root = cache_dir()
    setups = sorted(root.glob("sim-setup-*.npz")) if root.is_dir() else []
    aot = sorted(p for p in (root / "aot").iterdir() if p.is_dir()) if (root / "aot").is_dir() else []
    jit = [(d, _our_jit_files(d)) for d in jit_cache_dirs()]
    return {
        "root": str(root),
        "compiled_tag": compiled_tag(),
        "setups": {"count": len(setups), "bytes": _size(setups)},
        "aot": {"builds": [p.name for p in aot], "bytes": _size(aot),
                "current": any(p.name == compiled_tag() for p in aot)},
        "jit": [{"dir": str(d), "files": len(fs), "bytes": _size(fs)} for d, fs in jit],
    }


def clear() -> dict:
    """Remove every cached setup, ahead-of-time build and hevval's JIT files; returns counts."""
    root = cache_dir()
    n_setup = n_aot = n_jit = 0
    if root.is_dir():
        for p in root.glob("sim-setup-*.npz"):
            p.unlink(missing_ok=True)
            n_setup += 1
        if (root / "aot").is_dir():
            n_aot = sum(1 for p in (root / "aot").iterdir() if p.is_dir())
            shutil.rmtree(root / "aot", ignore_errors=True)
    for d in jit_cache_dirs():
        for f in _our_jit_files(d):
            f.unlink(missing_ok=True)
            n_jit += 1
        (d / _STAMP).unlink(missing_ok=True)
    return {"setups": n_setup, "aot_builds": n_aot, "jit_files": n_jit}
