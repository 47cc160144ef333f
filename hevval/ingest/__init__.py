"""Readers and writers: every log format becomes a :class:`~hevval.core.run.Run`.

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

from hevval.core.errors import HevvalInputError
from hevval.ingest import mapping as _mapping
from hevval.core.run import DEFAULT_RATE, Run, RunMeta, file_sha256

#: file suffix -> reader module (imported lazily: each pulls in its own libraries)
READERS = {
    ".csv": "hevval.ingest.delimited",
    ".mcap": "hevval.ingest.mcap",
    ".parquet": "hevval.ingest.parquet",
    ".log": "hevval.ingest.can",
    ".asc": "hevval.ingest.can",
    ".blf": "hevval.ingest.can",
    ".trc": "hevval.ingest.can",
    ".mf4": "hevval.ingest.mdf",
    ".mdf": "hevval.ingest.mdf",
}
WRITERS = {".csv": "hevval.ingest.delimited", ".mcap": "hevval.ingest.mcap", ".parquet": "hevval.ingest.parquet"}


def _suffix(path: Path) -> str:
    """The format suffix; for a gzip-compressed log (``run.csv.gz``) the inner one."""
    suffixes = [x.lower() for x in path.suffixes]
    if len(suffixes) >= 2 and suffixes[-1] == ".gz":
        return suffixes[-2]
    return path.suffix.lower()


def _module(table: dict, path: Path, what: str):
    suffix = _suffix(path)
    if suffix not in table:
        raise HevvalInputError(path, f"unknown file type '{suffix or '(none)'}' to {what} "
                                     f"(known: {', '.join(sorted(table))})")
    return importlib.import_module(table[suffix])


def read_raw(path, mapping=None, dbc=None, duplicates: str | None = None):
    """The raw log of ``path`` (source names, no mapping applied) and the mapping used.

    ``duplicates`` overrides the mapping's ``[time] duplicates`` for the time column of a
    CSV or Parquet file ("keep" leaves repeated stamps in place, for ``inspect``)."""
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
    if duplicates is not None:
        opts["duplicates"] = duplicates
    if path.suffix.lower() != ".gz":
        return reader.read_raw(path, mapping=mapping, **opts), mapping
    return _read_gzipped(reader, path, mapping, opts), mapping


def _read_gzipped(reader, path: Path, mapping, opts):
    """Any format, gzip-compressed: inflated through a capped stream into an anonymous
    in-memory file (``memfd``: no name on disk, so nothing is left behind if the process
    is killed) that the reader opens as usual; errors still name the user's file.

    gzip carries no trustworthy inflated size (ISIZE is modulo 4 GiB and written by
    the sender), so the bound is :data:`hevval.core.limits.MAX_INFLATED`, checked block by block.
    """
    import gzip
    import zlib

    from hevval.core.limits import MAX_INFLATED

    cap = MAX_INFLATED.value
    fd = os.memfd_create("hevval-gunzip", os.MFD_CLOEXEC)
    try:
        total = 0
        try:
            with gzip.open(path, "rb") as src:
                while block := src.read(1 << 20):
                    total += len(block)
                    if total > cap:
                        MAX_INFLATED.check(path, total, "gzip input inflates past the cap (stopped at)")
                    os.write(fd, block)
        except (OSError, EOFError, zlib.error) as e:
            raise HevvalInputError(path, f"not a readable gzip file: {e}") from None
        if total == 0:
            raise HevvalInputError(path, "empty file (after decompression)")
        inner = f"/proc/self/fd/{fd}"
        try:
            return reader.read_raw(inner, mapping=mapping, suffix=_suffix(path), **opts)
        except HevvalInputError as e:
            if e.path == inner:
                raise HevvalInputError(path, e.what) from None
            raise
    finally:
        os.close(fd)


def read(path, mapping=None, dbc=None, rate: float = DEFAULT_RATE) -> Run:
    """Read a log into a canonical run on a ``rate`` [Hz] time base.

    ``mapping`` is a :class:`~hevval.ingest.mapping.Mapping` or the path of a
    mapping TOML; ``dbc`` is the DBC file (or list of files) for raw CAN logs.
    Bad input raises :class:`~hevval.core.errors.HevvalInputError`.
    """
    from hevval.core.limits import check_rate

    path = Path(path)
    rate = check_rate(None, rate)  # before the file is read: a bad --rate is not the log's fault
    raw, mapping = read_raw(path, mapping, dbc)
    uses: dict = {}
    signals = _mapping.apply(raw, mapping, path, uses)
    extra = {"format": raw.format, **raw.extra}
    # each channel as logged, before the common time base: a polled 0.2 Hz signal must not pass for 20 Hz
    extra["native_rates"] = {name: _native(sig) for name, sig in signals.items()}
    if uses:  # how each mapped channel's unit was decided; "taken as SI" is worth a look
        extra["unit_sources"] = {k: {"found": u.found, "from": u.used, "to": u.to, "by": u.by}
                                 for k, u in uses.items()}
    meta = RunMeta(source=str(path), sha256=file_sha256(path), start_time=raw.start_time, extra=extra)
    run = Run.from_signals(signals, rate=rate, meta=meta, path=path)
    for name, why in run.meta.extra.get("dropped_channels", {}).items():
        import sys

        from hevval.core.errors import escape

        print(f"warning: {escape(str(path))}: channel '{escape(name)}' left out ({why}); "
              "checks that need it are skipped", file=sys.stderr)
    warn(path, run.meta.extra)
    warn_gaps(run, path)
    return run


def _native(sig) -> dict:
    """Samples and mean rate [Hz] of one signal as logged (distinct stamps)."""
    import numpy as np

    t = np.unique(np.asarray(sig.t, dtype=float))
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    return {"samples": int(t.size), "rate_hz": (t.size - 1) / span if span > 0 else float("nan")}


def warn(path, extra: dict) -> None:
    """One line on stderr per counted problem a reader kept going over (``extra["warnings"]``:
    broken ISO-TP responses of a pair the mapping uses ...), for every command that reads a log."""
    import sys

    from hevval.core.errors import escape

    for w in extra.get("warnings", []):
        print(f"warning: {escape(str(path))}: {escape(w)}", file=sys.stderr)


def warn_gaps(run: Run, path) -> None:
    """One line on stderr per channel with a gap (:func:`hevval.core.run.gap_limit`): not bridged."""
    import sys

    from hevval.core.errors import escape
    from hevval.core.run import GAP_FACTOR, MIN_GAP_S

    for name, gaps in (run.meta.extra.get("gaps") or {}).items():
        longest = max(gaps, key=lambda g: g[1] - g[0])
        print(f"warning: {escape(str(path))}: channel '{escape(name)}' has {len(gaps)} gap(s) longer than "
              f"{GAP_FACTOR:g} sample intervals and {MIN_GAP_S:g} s (longest {longest[1] - longest[0]:.3g} s from "
              f"t = {longest[0]:.6g} s): not interpolated across; checks score around them", file=sys.stderr)


def write(run: Run, path, mcap_encoding: str = "cdr") -> None:
    """Write ``run`` in the native layout chosen by the suffix of ``path`` (atomically);
    ``.gz`` after the suffix compresses the file.  ``mcap_encoding`` (``"cdr"`` or ``"json"``)
    chooses the messages of an MCAP file (:func:`hevval.ingest.mcap.write`)."""
    path = Path(path)
    module = _module(WRITERS, path, "write")
    opts = {"encoding": mcap_encoding} if module.__name__.endswith(".mcap") else {}
    if path.suffix.lower() != ".gz":
        module.write(run, path, **opts)
        return
    import gzip
    import shutil
    import tempfile

    from hevval.core.atomic import atomic_path

    with tempfile.TemporaryDirectory(prefix="hevval-") as d:
        inner = Path(d) / path.with_suffix("").name
        module.write(run, inner, **opts)
        # no file name and no time stamp in the gzip header: same run, same bytes
        with atomic_path(path) as tmp, open(inner, "rb") as src, open(tmp, "wb") as raw, \
                gzip.GzipFile(filename="", fileobj=raw, mode="wb", mtime=0) as dst:
            shutil.copyfileobj(src, dst, 1 << 20)


__all__ = ["read", "read_raw", "write", "READERS", "WRITERS", "Run", "RunMeta", "replace"]
