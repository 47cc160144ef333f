"""Readers and writers: every log format becomes a :class:`~hevval.run.Run`.

``read(path, mapping=None, dbc=None, rate=20.0)`` picks the reader by file
type; each reader only turns its format into named signals
(:class:`~hevval.ingest.raw.RawLog`), and the mapping (names, units, signs) is
applied once, here, for all formats.  ``write(run, path)`` writes the native
layout of ``.csv``, ``.mcap`` and ``.parquet``.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import replace
from pathlib import Path

from hevval.errors import HevvalInputError
from hevval.ingest import mapping as _mapping
from hevval.run import DEFAULT_RATE, Run, RunMeta, file_sha256

#: file suffix -> reader module (imported lazily: each pulls in its own libraries)
READERS = {
    ".csv": "hevval.ingest.csv",
    ".mcap": "hevval.ingest.mcap",
    ".parquet": "hevval.ingest.parquet",
    ".log": "hevval.ingest.can",
    ".asc": "hevval.ingest.can",
    ".blf": "hevval.ingest.can",
    ".trc": "hevval.ingest.can",
    ".mf4": "hevval.ingest.mdf",
    ".mdf": "hevval.ingest.mdf",
}
WRITERS = {".csv": "hevval.ingest.csv", ".mcap": "hevval.ingest.mcap", ".parquet": "hevval.ingest.parquet"}


def _module(table: dict, path: Path, what: str):
    suffix = path.suffix.lower()
    if suffix not in table:
        raise HevvalInputError(path, f"unknown file type '{suffix or '(none)'}' to {what} "
                                     f"(known: {', '.join(sorted(table))})")
    return importlib.import_module(table[suffix])


def read_raw(path, mapping=None, dbc=None):
    """The raw log of ``path`` (source names, no mapping applied) and the mapping used."""
    path = Path(path)
    if isinstance(mapping, (str, os.PathLike)):
        mapping = _mapping.load(mapping)
    reader = _module(READERS, path, "read")
    if not path.exists():
        raise HevvalInputError(path, "no such file")
    if path.is_dir():
        raise HevvalInputError(path, "is a directory, not a log file")
    if path.stat().st_size == 0:
        raise HevvalInputError(path, "empty file")
    opts = {} if dbc is None else {"dbc": dbc}
    return reader.read_raw(path, mapping=mapping, **opts), mapping


def read(path, mapping=None, dbc=None, rate: float = DEFAULT_RATE) -> Run:
    """Read a log into a canonical run on a ``rate`` [Hz] time base.

    ``mapping`` is a :class:`~hevval.ingest.mapping.Mapping` or the path of a
    mapping TOML; ``dbc`` is the DBC file (or list of files) for raw CAN logs.
    Bad input raises :class:`~hevval.errors.HevvalInputError`.
    """
    path = Path(path)
    raw, mapping = read_raw(path, mapping, dbc)
    signals = _mapping.apply(raw, mapping, path)
    meta = RunMeta(source=str(path), sha256=file_sha256(path), start_time=raw.start_time,
                   extra={"format": raw.format, **raw.extra})
    return Run.from_signals(signals, rate=rate, meta=meta, path=path)


def write(run: Run, path) -> None:
    """Write ``run`` in the native layout chosen by the suffix of ``path`` (atomically)."""
    path = Path(path)
    _module(WRITERS, path, "write").write(run, path)


__all__ = ["read", "read_raw", "write", "READERS", "WRITERS", "Run", "RunMeta", "replace"]
