"""ASAM MDF4 files (``.mf4``/``.mdf``) through asammdf.

Two kinds of MF4 exist and both are read:

* **bus logging** (CANedge and other loggers): channel groups holding a
  ``CAN_DataFrame`` structure (``ID``, ``IDE``, ``BusChannel``, ``DLC``,
  ``DataLength``, ``DataBytes``).  Its raw frames become the same
  :class:`~hevval.ingest.candecode.Frames` arrays as a candump log and are
  decoded by the same vectorised decoder with ``--dbc`` (source names as in
  :mod:`hevval.ingest.can`).  Frames of both directions (Rx and Tx groups)
  are kept: both were on the bus.  ``BusChannel`` N is bus ``can<N-1>``.
* **ordinary channels** (bench systems): each numeric channel is a signal
  under its channel name; channel units are in ``RawLog.extra["units"]``.

Times are seconds from the measurement start, which is ``start_time``.
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

import numpy as np

from hevval.core.errors import HevvalInputError
from hevval.ingest.candecode import Frames
from hevval.ingest.mapping import Mapping
from hevval.ingest.raw import RawLog
from hevval.core.run import Signal

FRAME = "CAN_DataFrame"


@contextlib.contextmanager
def _quiet():
    """asammdf prints the tracebacks of files it cannot finalize to stdout, logs to stderr, and
    leaves half-built objects whose ``__del__`` fails: none of that may reach the user (the
    file's problem is reported once, as a :class:`HevvalInputError`)."""
    import gc
    import io
    import logging

    log = logging.getLogger("asammdf")
    level, hook = log.level, sys.unraisablehook
    log.setLevel(logging.CRITICAL + 1)
    sys.unraisablehook = lambda _: None
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        gc.collect()  # the half-built objects, while their failing __del__ is muted
        sys.unraisablehook = hook
        log.setLevel(level)


@contextlib.contextmanager
def _broken_file(path):
    """An exception raised inside asammdf while it reads the file's blocks (it raises
    MdfException, ValueError, struct.error, ... for broken files, found by fuzzing) is bad
    input; one raised in hevval's own code stays a bug."""
    import traceback

    try:
        yield
    except HevvalInputError:
        raise
    except Exception as e:
        frames = traceback.extract_tb(e.__traceback__)
        if not frames or f"{os.sep}asammdf{os.sep}" not in frames[-1].filename:
            raise
        from hevval.core.errors import excerpt

        raise HevvalInputError(path, f"not a readable MDF file: "
                                     f"{excerpt(' '.join(str(e).split()) or type(e).__name__, 120)}") from None


def _open(path):
    from hevval.core.errors import require_extra

    require_extra("asammdf", "mdf", "reading MDF4", path)
    from asammdf import MDF

    from hevval.ingest._inflate import check_mf4

    check_mf4(path)  # DZ blocks bounded before asammdf inflates them without a cap
    try:
        return MDF(str(path))
    except Exception as e:  # asammdf raises many types for non-MDF input
        raise HevvalInputError(path, f"not a readable MDF file: {' '.join(str(e).split()) or type(e).__name__}") from None


def _bus_groups(mdf) -> list[int]:
    out = []
    for i, g in enumerate(mdf.groups):
        names = {c.name for c in g.channels}
        if FRAME in names and f"{FRAME}.ID" in names and f"{FRAME}.DataBytes" in names:
            out.append(i)
    return out


def _start_time(mdf) -> float | None:
    try:
        return float(mdf.start_time.timestamp())
    except Exception:  # naive or missing header time
        return None


def read_frames(path: str | os.PathLike, mdf=None) -> tuple[Frames, dict] | None:
    """Raw CAN frames of an MF4 bus-logging file, or None if it has no ``CAN_DataFrame`` group."""
    with _quiet(), _broken_file(path):
        return _read_frames(path, mdf)


def _read_frames(path, mdf=None):
    mdf = mdf or _open(path)
    groups = _bus_groups(mdf)
    if not groups:
        return None
    parts = []
    n_fd = 0
    for gi in groups:
        if mdf.groups[gi].channel_group.cycles_nr == 0:
            continue
        names = {c.name for c in mdf.groups[gi].channels}

        def get(name, gi=gi):
            # physical values: CANedge stores BusChannel, IDE, DataLength with conversions
            s = mdf.get(f"{FRAME}.{name}", group=gi)
            return s.samples, s.timestamps

        ids, t = get("ID")
        ids = np.asarray(ids).astype(np.uint64)
        data, _ = get("DataBytes")
        data = np.asarray(data)
        if data.dtype == object:  # variable-length payloads: pad to the widest frame
            rows = [np.frombuffer(bytes(d), dtype=np.uint8) for d in data]
            width = max([8] + [r.size for r in rows])
            mat = np.zeros((len(rows), width), dtype=np.uint8)
            for k, r in enumerate(rows):
                mat[k, :r.size] = r
            data = mat
        data = data.astype(np.uint8, copy=False).reshape(len(t), -1)
        # Bit 31 of the MDF ID flags an extended identifier on some writers; IDE is the standard field.
        ext = (ids >> np.uint64(31)) & np.uint64(1)
        if "CAN_DataFrame.IDE" in names:
            ext = ext | np.asarray(get("IDE")[0]).astype(np.uint64)
        ext = ext.astype(bool) | ((ids & np.uint64(0x1FFFFFFF)) > 0x7FF)
        if f"{FRAME}.DataLength" in names:
            length = np.asarray(get("DataLength")[0]).astype(np.uint16)
        else:
            dlc = np.asarray(get("DLC")[0]).astype(np.int64)
            fd_len = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64])
            length = fd_len[np.clip(dlc, 0, 15)].astype(np.uint16)
        length = np.minimum(length, data.shape[1]).astype(np.uint16)
        if f"{FRAME}.BusChannel" in names:
            ch = np.asarray(get("BusChannel")[0]).astype(np.int64)
        else:
            ch = np.ones(len(t), dtype=np.int64)
        if f"{FRAME}.EDL" in names:
            n_fd += int(np.count_nonzero(np.asarray(get("EDL")[0])))
        codes, inv = np.unique(ch, return_inverse=True)
        labels = [f"can{max(int(c) - 1, 0)}" for c in codes]
        parts.append(Frames(np.asarray(t, dtype=float), (ids & np.uint64(0x1FFFFFFF)).astype(np.uint32), ext,
                            inv.astype(np.int16), length, data, labels))
    frames = Frames.concat(parts)
    return frames, {"fd_frames": n_fd, "mdf_bus_groups": len(groups)}


def _channels(path, mdf, wanted: set[str] | None) -> tuple[dict[str, Signal], dict[str, str]]:
    signals: dict[str, Signal] = {}
    units: dict[str, str] = {}
    for gi, g in enumerate(mdf.groups):
        master = mdf.masters_db.get(gi)
        for ci, c in enumerate(g.channels):
            name = c.name
            if ci == master or name in signals or (wanted is not None and name not in wanted):
                continue
            try:
                s = mdf.get(name, group=gi, index=ci)
            except Exception:
                continue
            v = np.asarray(s.samples)
            if v.ndim != 1 or v.dtype.kind not in "biuf" or v.size == 0:
                continue  # text, byte arrays and structures are not signals
            t = np.asarray(s.timestamps, dtype=float)
            if t.size >= 2 and np.any(np.diff(t) <= 0):
                # one channel repeated stamps (coarse clock): keep the last value of each stamp
                keep = np.r_[np.diff(t) > 0, True]
                t, v = t[keep], v[keep]
            signals[name] = Signal(t, v.astype(float))
            units[name] = s.unit or ""
    return signals, units


def read_raw(path: str | os.PathLike, mapping: Mapping | None = None, dbc=None, **_) -> RawLog:
    """Read an MF4: bus logging decoded with ``dbc``, or ordinary channels by name."""
    path = Path(path)
    with _quiet(), _broken_file(path):
        return _read_raw(path, mapping, dbc)


def _read_raw(path: Path, mapping, dbc) -> RawLog:
    mdf = _open(path)
    try:
        start = _start_time(mdf)
        got = _read_frames(path, mdf)
        if got is not None:
            frames, info = got
            if dbc is None:
                from hevval.ingest.can import can_options

                if not can_options(mapping).dbc:
                    raise HevvalInputError(path, "MF4 holds raw CAN frames (CAN_DataFrame); give --dbc to decode them")
            from hevval.ingest.can import rawlog_from_frames

            return rawlog_from_frames(path, frames, mapping, dbc, "mf4-can", info, start_time=start)
        wanted = None if mapping is None else set(mapping.sources)
        signals, units = _channels(path, mdf, wanted)
        if not signals:
            if wanted:
                raise HevvalInputError(path, f"MF4 has no CAN_DataFrame group and none of the mapped channels "
                                             f"{', '.join(sorted(wanted)[:6])}")
            raise HevvalInputError(path, "MF4 has neither a CAN_DataFrame group nor numeric channels")
        return RawLog(signals=signals, start_time=start, format="mf4", extra={"units": units})
    finally:
        mdf.close()
