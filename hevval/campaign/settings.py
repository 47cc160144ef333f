"""What a validation task needs besides the run, and a fingerprint of it.

Two campaigns with the same settings fingerprint and a run of the same SHA-256 would
produce the same rows, so the second one skips that run.  The fingerprint hashes the
*contents* of every settings file (mapping, DBCs, every file of the vehicle directory, the
gate file), not their names, so an edited fuel map in a vehicle subfolder counts as new.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

from hevval.core.errors import HevvalInputError


@dataclass(frozen=True)
class ValidateSettings:
    """Settings of ``hevval validate`` shared by every run of a campaign (paths as strings)."""

    mapping: str | None = None
    dbc: tuple[str, ...] = ()
    vehicle: str | None = None  # vehicle directory; None = the reference bus
    gates: str | None = None  # gate file merged over the shipped defaults; None = the defaults alone
    gates_only: bool = False  # the gate file alone, without the defaults
    rate: float = 20.0  # common time base [Hz]
    checks: tuple[str, ...] | None = None  # None = every check
    soc0: str | None = None  # --soc0: a number or "ocv", as text
    fingerprint: str = field(default="", compare=False)

    def resolved(self) -> "ValidateSettings":
        """The same settings with absolute paths (workers may run elsewhere) and the fingerprint set."""
        from hevval.models.params import default_vehicle_dir

        ab = (lambda p: None if p is None else str(Path(p).resolve()))
        s = ValidateSettings(mapping=ab(self.mapping), dbc=tuple(ab(d) for d in self.dbc),
                             vehicle=ab(self.vehicle or default_vehicle_dir()),
                             gates=ab(self.gates), gates_only=bool(self.gates_only), rate=float(self.rate),
                             checks=None if self.checks is None else tuple(sorted(self.checks)), soc0=self.soc0)
        if s.gates_only and s.gates is None:
            raise HevvalInputError(None, "--gates-only needs --gates FILE")
        return ValidateSettings(**{**s.__dict__, "fingerprint": _fingerprint(s)})


def _file_digest(h, path: Path) -> None:
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError as e:
        raise HevvalInputError(path, f"cannot read settings file: {e.strerror}") from None


def _fingerprint(s: ValidateSettings) -> str:
    from hevval import __version__
    h = hashlib.sha256()
    from hevval.validation.pipeline import DEFAULT_GATES

    h.update(f"hevval {__version__}\nrate {s.rate!r}\nchecks {s.checks!r}\nsoc0 {s.soc0!r}\n".encode())
    # the gates applied: the defaults (unless --gates-only) and the user's file merged over them
    defaults = None if s.gates_only else str(DEFAULT_GATES)
    for label, p in (("mapping", s.mapping), ("default gates", defaults), ("gates", s.gates),
                     *(("dbc", d) for d in s.dbc)):
        h.update(f"{label}\n".encode())
        if p is not None:
            _file_digest(h, Path(p))
    if s.vehicle is not None:
        root = Path(s.vehicle)
        if not root.is_dir():
            raise HevvalInputError(root, "vehicle directory not found")
        for f in sorted(q for q in root.rglob("*") if q.is_file()):
            h.update(f"vehicle/{f.relative_to(root).as_posix()}\n".encode())
            _file_digest(h, f)
    return h.hexdigest()


def expand_runs(patterns: list[str]) -> list[str]:
    """Every file the glob ``patterns`` match (``**`` recursive), in a stable order, each once.

    A pattern with a scheme (``s3://...``, ``file://...``) is expanded through fsspec.
    """
    import glob

    found: list[str] = []
    for pat in patterns:
        if "://" in pat:
            try:
                import fsspec
            except ImportError:
                raise HevvalInputError(pat, "URLs need fsspec: pip install 'hevval[dask]'") from None
            fs, _, paths = fsspec.get_fs_token_paths(pat)
            proto = fs.protocol[0] if isinstance(fs.protocol, (tuple, list)) else fs.protocol
            found += sorted(f"{proto}://{p.lstrip('/') if proto != 'file' else p}" for p in paths)
        else:
            found += sorted(p for p in glob.glob(os.path.expanduser(pat), recursive=True) if os.path.isfile(p))
    seen, out = set(), []
    for p in found:
        key = p if "://" in p else str(Path(p).resolve())
        if key not in seen:
            seen.add(key)
            out.append(p)
    if not out:
        raise HevvalInputError(None, f"no run matches {' '.join(repr(p) for p in patterns)}")
    return out
