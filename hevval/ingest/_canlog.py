"""Raw CAN frame logs into :class:`~hevval.ingest.candecode.Frames` arrays.

* candump ``-l`` text (``.log``): a numba parser over the file's bytes (the
  python-can reader builds one ``Message`` object per line, which costs more
  than all of the decoding).
* Vector ASC and BLF, PEAK TRC: python-can's readers; the one Python loop over
  frames of hevval is here, copying each message into flat arrays.

Bus labels: candump interface names are kept as logged (``can0``, ``vcan1``);
numbered channels become ``can<N>`` with N counted from 0, as python-can and
SocketCAN count them: Vector ASC/BLF channel 1, PEAK TRC bus 1 and CANedge
``CAN1`` are all ``can0`` (the CANedge tools' candump export names them so too,
which keeps the MF4 and candump copies of one log alike).  Remote and error frames carry no signal data and are counted,
not decoded.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hevval.core.errors import HevvalInputError
from hevval.ingest.candecode import Frames

MAX_IFACES = 64

try:  # numba is a dependency; the fallback keeps the reader usable without a compiler
    import numba

    _njit = numba.njit(cache=True, nogil=True)
except Exception:  # pragma: no cover
    numba = None

    def _njit(f):
        return f


@_njit
def _hexval(c):
    if 48 <= c <= 57:
        return c - 48
    if 65 <= c <= 70:
        return c - 55
    if 97 <= c <= 102:
        return c - 87
    return -1


@_njit
def _parse_candump(buf, t, ids, ext, iface, length, data, flags, if_start, if_len):
    """Parse candump ``-l`` lines ``(sec.frac) iface ID#DATA`` / ``ID##F DATA`` / ``ID#R``.

    Fills the output arrays; returns (frames, interfaces, bad line number or
    -1, remote frames, error frames).  Blank lines are skipped.
    """
    n = buf.size
    pos = 0
    row = 0
    line = 0
    nif = 0
    remote = 0
    errors = 0
    while pos < n:
        line += 1
        # line bounds
        end = pos
        while end < n and buf[end] != 10:
            end += 1
        stop = end
        while stop > pos and (buf[stop - 1] == 13 or buf[stop - 1] == 32 or buf[stop - 1] == 9):
            stop -= 1
        p = pos
        pos = end + 1
        while p < stop and (buf[p] == 32 or buf[p] == 9):
            p += 1
        if p >= stop:
            continue
        # (timestamp)
        if buf[p] != 40:
            return row, nif, line, remote, errors
        p += 1
        ip = 0.0
        nd = 0
        while p < stop and 48 <= buf[p] <= 57:
            ip = ip * 10.0 + (buf[p] - 48)
            p += 1
            nd += 1
        fp = 0.0
        div = 1.0
        if p < stop and buf[p] == 46:
            p += 1
            while p < stop and 48 <= buf[p] <= 57:
                fp = fp * 10.0 + (buf[p] - 48)
                div *= 10.0
                p += 1
        if nd == 0 or p >= stop or buf[p] != 41:
            return row, nif, line, remote, errors
        p += 1
        while p < stop and buf[p] == 32:
            p += 1
        # interface
        s0 = p
        while p < stop and buf[p] != 32 and buf[p] != 9:
            p += 1
        ilen = p - s0
        if ilen == 0:
            return row, nif, line, remote, errors
        while p < stop and (buf[p] == 32 or buf[p] == 9):
            p += 1
        code = -1
        for k in range(nif):
            if if_len[k] == ilen:
                same = True
                for q in range(ilen):
                    if buf[if_start[k] + q] != buf[s0 + q]:
                        same = False
                        break
                if same:
                    code = k
                    break
        if code < 0:
            if nif >= if_start.size:
                return row, nif, line, remote, errors
            if_start[nif] = s0
            if_len[nif] = ilen
            code = nif
            nif += 1
        # identifier
        fid = 0
        nh = 0
        while p < stop and buf[p] != 35:
            h = _hexval(buf[p])
            if h < 0:
                return row, nif, line, remote, errors
            fid = fid * 16 + h
            nh += 1
            p += 1
        if p >= stop or nh == 0 or nh > 8:
            return row, nif, line, remote, errors
        p += 1  # '#'
        fd = False
        fl = 0
        if p < stop and buf[p] == 35:  # '##<flags>': CAN FD
            fd = True
            p += 1
            if p >= stop:
                return row, nif, line, remote, errors
            fl = _hexval(buf[p])
            if fl < 0:
                return row, nif, line, remote, errors
            p += 1
        if p < stop and (buf[p] == 82 or buf[p] == 114):  # 'R': remote request, no data
            remote += 1
            continue
        if nh == 8 and (fid & 0x20000000) != 0:  # CAN_ERR_FLAG: error frame
            errors += 1
            continue
        nb = 0
        while p + 1 < stop and buf[p] != 32 and buf[p] != 9:
            if buf[p] == 46:  # candump may separate bytes with '.'
                p += 1
                continue
            hi = _hexval(buf[p])
            lo = _hexval(buf[p + 1])
            if hi < 0 or lo < 0 or nb >= 64:
                return row, nif, line, remote, errors
            data[row, nb] = hi * 16 + lo
            nb += 1
            p += 2
        if p < stop and buf[p] != 32 and buf[p] != 9:  # odd number of hex digits
            return row, nif, line, remote, errors
        t[row] = ip + fp / div
        ids[row] = fid & 0x1FFFFFFF
        ext[row] = nh > 3
        iface[row] = code
        length[row] = nb
        flags[row] = fl + (16 if fd else 0)
        row += 1
    return row, nif, -1, remote, errors


def read_candump(path: str | os.PathLike) -> tuple[Frames, dict]:
    """Frames of a candump ``-l`` log; second value: counts of skipped frame types."""
    from hevval.core.limits import MAX_MEMORY

    raw = np.fromfile(path, dtype=np.uint8)
    # every frame line holds a '#': blank lines or other text cost no rows
    n_lines = min(int(np.count_nonzero(raw == 35)), int(np.count_nonzero(raw == 10)) + 1)
    MAX_MEMORY.check(path, n_lines * 80.0, f"arrays for up to {n_lines} frames")
    t = np.empty(n_lines, dtype=np.float64)
    ids = np.empty(n_lines, dtype=np.uint32)
    ext = np.empty(n_lines, dtype=np.bool_)
    iface = np.empty(n_lines, dtype=np.int16)
    length = np.empty(n_lines, dtype=np.uint16)
    data = np.zeros((n_lines, 64), dtype=np.uint8)
    flags = np.empty(n_lines, dtype=np.uint8)
    if_start = np.zeros(MAX_IFACES, dtype=np.int64)
    if_len = np.zeros(MAX_IFACES, dtype=np.int64)
    rows, nif, bad, remote, errors = _parse_candump(raw, t, ids, ext, iface, length, data, flags, if_start, if_len)
    if bad >= 0:
        from hevval.core.errors import excerpt

        nl = np.flatnonzero(raw == 10)
        a = int(nl[bad - 2]) + 1 if bad >= 2 else 0
        b = int(nl[bad - 1]) if bad - 1 < nl.size else raw.size
        text = raw[a:min(b, a + 200)].tobytes().decode("utf-8", "replace").strip()
        raise HevvalInputError(path, f"line {bad}: not a candump -l frame line: {excerpt(text, 80)!r} "
                                     "(expected '(seconds) iface ID#DATA')")
    names = [raw[if_start[k]:if_start[k] + if_len[k]].tobytes().decode("utf-8", "replace") for k in range(nif)]
    width = max(8, int(length[:rows].max()) if rows else 8)
    frames = Frames(t[:rows], ids[:rows], ext[:rows], iface[:rows], length[:rows],
                    np.ascontiguousarray(data[:rows, :width]), names)
    return frames, {"remote_frames": int(remote), "error_frames": int(errors),
                    "fd_frames": int(np.count_nonzero(flags[:rows] & 16))}


def read_python_can(path: str | os.PathLike, suffix: str | None = None) -> tuple[Frames, dict]:
    """Frames of an ASC, BLF or TRC log through python-can's readers (``suffix``: the format)."""
    import can

    path = Path(path)
    suffix = (suffix or path.suffix).lower()
    # python-can numbers ASC/BLF channels from 0, TRC buses from 1 (as in the file)
    base = -1 if suffix == ".trc" else 0
    t, ids, ext, bus, length, chunks = [], [], [], [], [], []
    buses: dict[str, int] = {}
    remote = errors = fd = 0
    try:
        if suffix == ".blf":
            from hevval.ingest._inflate import check_blf

            check_blf(path)
        reader = {".asc": can.ASCReader, ".blf": can.BLFReader, ".trc": can.TRCReader}[suffix](str(path))
        with reader:
            for msg in reader:
                if msg.is_error_frame:
                    errors += 1
                    continue
                if msg.is_remote_frame:
                    remote += 1
                    continue
                ch = msg.channel
                label = "can0" if ch is None else (f"can{int(ch) + base}" if isinstance(ch, int) else str(ch))
                code = buses.setdefault(label, len(buses))
                d = bytes(msg.data)
                if not 0 <= msg.arbitration_id <= 0x1FFFFFFF or len(d) > 64:
                    # python-can passes on whatever a broken line holds (found by fuzzing a TRC)
                    raise HevvalInputError(path, f"frame {len(t) + 1}: identifier 0x{msg.arbitration_id:X} with "
                                                 f"{len(d)} data bytes is not a CAN frame (29-bit identifier, "
                                                 "64 bytes at most)")
                t.append(msg.timestamp)
                ids.append(msg.arbitration_id)
                ext.append(msg.is_extended_id)
                bus.append(code)
                length.append(len(d))
                chunks.append(d)
                fd += bool(msg.is_fd)
    except HevvalInputError:
        raise
    except Exception as e:  # python-can raises assorted errors for broken files
        raise HevvalInputError(path, f"not a readable {suffix[1:].upper()} CAN log: "
                                     f"{' '.join(str(e).split()) or type(e).__name__}") from None
    n = len(t)
    width = max([8] + length)
    data = np.zeros((n, width), dtype=np.uint8)
    if n:
        flat = np.frombuffer(b"".join(c.ljust(width, b"\0") for c in chunks), dtype=np.uint8)
        data[:] = flat.reshape(n, width)
    frames = Frames(np.array(t, dtype=float), np.array(ids, dtype=np.uint32), np.array(ext, dtype=bool),
                    np.array(bus, dtype=np.int16), np.array(length, dtype=np.uint16), data, list(buses))
    return frames, {"remote_frames": remote, "error_frames": errors, "fd_frames": fd}


def read_frames(path: str | os.PathLike, suffix: str | None = None) -> tuple[Frames, dict]:
    """Frames of any raw CAN log (by ``suffix``, default the path's), in time order."""
    path = Path(path)
    suffix = (suffix or path.suffix).lower()
    if suffix == ".log":
        frames, info = read_candump(path)
    else:
        frames, info = read_python_can(path, suffix)
    return frames.sorted(), info
