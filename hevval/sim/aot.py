"""An ahead-of-time compiled copy of the step loop, so that a fresh process
simulates without numba's start-up.

The JIT costs a fresh interpreter about 0.7 s before its first step --
importing numba, initialising its CPU target (which imports scipy.linalg for
a BLAS check) and loading the cached machine code -- twenty times the 35 ms a
whole HWFET takes.  ``numba.pycc`` compiles the same Python source of
:func:`hevval.sim.loop.run_loop` (and the helpers it calls) into an ordinary
extension module that needs only numpy.  hevval builds it once per version of
the loop's sources, compile settings, numba and
Python (:func:`hevval.sim.cache.compiled_tag`), in a subprocess, into its cache directory (``~/.cache/hevval/aot`` or
``$HEVVAL_CACHE_DIR/aot``; about 10 s, the time a cold JIT compile takes
anyway), and loads it from there.

Where it cannot (no C compiler, a read-only cache, a numba without pycc, or
``HEVVAL_AOT=0``), the JIT runs as before; a failed build is remembered, so
it is tried once per source version, not in every process.

The module is compiled with the loop's own options (:mod:`hevval.sim._jit`, given to
pycc by :func:`hevval.sim._aot_build.loop_flags`) for the host CPU, as the JIT is; the
two agree to 1e-12 relative in the channels and to the bit in the accumulators, and
one machine with one configuration always gives the same bits.  The compiled module holds the GIL,
so :mod:`hevval.sim.batch` keeps the JIT (``nogil``) for its threads.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

MODULE = "_hevval_loop"
_FAILED = "build-failed.txt"
_loaded: dict[str, object] = {}


def enabled() -> bool:
    """False when ``HEVVAL_AOT=0`` (or ``false``/``no``/``off``) asks for the JIT."""
    return os.environ.get("HEVVAL_AOT", "1").strip().lower() not in ("0", "false", "no", "off")


def build_dir() -> Path:
    """Where the module of the current sources, flags, versions and CPU lives
    (:func:`hevval.sim.cache.compiled_tag`)."""
    from hevval.sim import cache
    return cache.cache_dir() / "aot" / cache.compiled_tag()


def module_path() -> Path:
    return build_dir() / (MODULE + (sysconfig.get_config_var("EXT_SUFFIX") or ".so"))


def build(target: Path | None = None, timeout: float = 600.0) -> tuple[bool, str]:
    """Compile the module into ``target`` (default :func:`module_path`) in a subprocess.

    Returns (ok, message).  The file appears atomically (built in a temporary
    directory beside it, then renamed), so concurrent builders do not clash.
    """
    target = target or module_path()
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent, prefix=".build-") as tmp:
        try:
            proc = subprocess.run([sys.executable, "-m", "hevval.sim._aot_build", tmp, MODULE],
                                  capture_output=True, text=True, timeout=timeout)
        except (OSError, subprocess.TimeoutExpired) as e:
            return False, f"could not run the compiler: {e}"
        built = [p for p in Path(tmp).iterdir() if p.name.startswith(MODULE) and p.suffix in (".so", ".pyd")]
        if proc.returncode != 0 or not built:
            tail = (proc.stderr or proc.stdout or "").strip().splitlines()[-3:]
            return False, " / ".join(tail) or f"exit code {proc.returncode}"
        os.replace(built[0], target)
    return True, str(target)


def _import(path: Path):
    loader = importlib.machinery.ExtensionFileLoader(MODULE, str(path))
    spec = importlib.util.spec_from_file_location(MODULE, str(path), loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def pending() -> bool:
    """True when the next :func:`run_loop` will build the module (a front end may say so:
    it takes about as long as a cold JIT compile)."""
    if not enabled():
        return False
    try:
        path = module_path()
    except OSError:
        return False
    return str(path) not in _loaded and _should_build(path)


def _should_build(path: Path) -> bool:
    return not path.exists() and not (path.parent / _FAILED).exists() and bool(shutil.which(_compiler()))


def run_loop():
    """The compiled loop with :func:`hevval.sim.loop.run_loop`'s signature, or None
    (disabled, or it cannot be built here).  Builds it on first use."""
    if not enabled():
        return None
    try:
        path = module_path()
    except OSError:
        return None
    key = str(path)
    if key in _loaded:
        return _loaded[key]
    fn = None
    try:
        if _should_build(path):
            ok, msg = build(path)
            if not ok:
                path.parent.mkdir(parents=True, exist_ok=True)
                (path.parent / _FAILED).write_text(msg + "\n")
        if path.exists():
            fn = _import(path).run_loop
    except (OSError, ImportError):
        fn = None
    _loaded[key] = fn
    return fn


def _compiler() -> str:
    """The C compiler pycc's distutils toolchain will call."""
    cc = os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc"
    return cc.split()[0]
