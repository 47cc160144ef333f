"""Keep numba's on-disk cache of the simulator consistent with its sources.

numba (``cache=True``) re-validates a cached function against its own source
file only; a compiled caller embeds its callees and the module constants of
:mod:`hevval.sim.layout`, so editing ``plant.py`` or ``layout.py`` alone would
leave a stale ``run_loop`` in the cache.  Before the first compiled call the
loop module calls :func:`check`, which fingerprints every source of the
compiled path and drops the package's cache files when the fingerprint changed.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_HERE = Path(__file__).resolve().parent


def _sources() -> list[Path]:
    """Every module of the simulator package (a new strategy is covered without a list to edit)
    and the model interpolation the loop's twins share."""
    return sorted(_HERE.rglob("*.py")) + [_HERE.parent / "models" / "maps.py"]


def fingerprint() -> str:
    h = hashlib.sha256()
    for f in _sources():
        h.update(str(f.relative_to(_HERE.parent)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def check() -> None:
    stamp = _HERE / "__pycache__" / "jit-sources.sha256"
    fp = fingerprint()
    try:
        if stamp.exists() and stamp.read_text().strip() == fp:
            return
        for d in (_HERE / "__pycache__", _HERE / "hcu" / "__pycache__"):
            if d.is_dir():
                for f in list(d.glob("*.nbi")) + list(d.glob("*.nbc")):
                    f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(fp + "\n")
    except OSError:
        pass  # a read-only install: its sources do not change either
