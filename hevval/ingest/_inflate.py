"""Compressed blocks checked before a third-party reader inflates them.

asammdf (MF4 ``##DZ`` blocks) and python-can (BLF log containers) inflate a
block with ``zlib.decompress`` and no output bound, so a 2 MB file can ask
for gigabytes.  Before either reader opens a file, every such block is
inflated here through a stream that stops one byte past the size the block
declares (and at :data:`hevval.core.limits.MAX_BLOCK`); the sum over the file is
held to :data:`hevval.core.limits.MAX_INFLATED`.  A block that lies about its size,
or a file whose blocks add up to more than the caps, is refused before any
big allocation.  Memory: one block's output at a time.
"""

from __future__ import annotations

import mmap
import os
import struct
import zlib

from hevval.core.errors import HevvalInputError
from hevval.core.limits import MAX_BLOCK, MAX_INFLATED


def _inflate_bounded(path, data, declared: int, where: str, wbits: int = 15) -> int:
    """Inflate ``data`` and return the real size; refuses a size above ``declared``
    without producing more than ``declared + 1`` bytes."""
    MAX_BLOCK.check(path, declared, f"{where} declares an inflated size that")
    d = zlib.decompressobj(wbits)
    try:
        out = len(d.decompress(data, declared + 1))
    except zlib.error as e:
        raise HevvalInputError(path, f"{where}: corrupt compressed data ({e})") from None
    if out > declared:
        raise HevvalInputError(path, f"{where} inflates to more than the {declared} bytes it declares")
    return out


def _mapped(path):
    with open(path, "rb") as f:
        if os.fstat(f.fileno()).st_size == 0:
            return None
        return mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)


_DZ = struct.Struct("<4s4xQQ2sBxIQQ")  # id, length, link count, org type, zip type, param, org len, data len


def check_mf4(path) -> None:
    """Every ``##DZ`` block of an MF4 file, bounded (see the module doc)."""
    buf = _mapped(path)
    if buf is None:
        return
    total = 0
    with buf:
        pos = buf.find(b"##DZ")
        while pos >= 0:
            if pos % 8 == 0 and pos + _DZ.size <= len(buf):
                _id, length, links, _org, ztype, _param, org_len, data_len = _DZ.unpack_from(buf, pos)
                # a real block header, not the four bytes somewhere inside data
                if ztype in (0, 1) and links == 0 and length == _DZ.size + data_len and pos + length <= len(buf):
                    where = f"DZ block at byte {pos}"
                    data = buf[pos + _DZ.size:pos + length]
                    total += _inflate_bounded(path, data, org_len, where)
                    MAX_INFLATED.check(path, total, "the DZ blocks of the file inflate to (at least)")
                    pos = buf.find(b"##DZ", pos + length)
                    continue
            pos = buf.find(b"##DZ", pos + 4)


_OBJ = struct.Struct("<4sHHLL")  # LOBJ, header size, header version, object size, object type
_CONTAINER = struct.Struct("<H6xL4x")  # compression method, uncompressed size
_LOG_CONTAINER = 10


def check_blf(path) -> None:
    """Every log container of a BLF file, bounded (see the module doc).  Anything that is
    not a well-formed object stops the walk; python-can then reports it."""
    buf = _mapped(path)
    if buf is None:
        return
    total = 0
    with buf:
        if buf[:4] != b"LOGG" or len(buf) < 8:
            return
        pos = struct.unpack_from("<L", buf, 4)[0]
        while pos + _OBJ.size <= len(buf):
            sig, _hs, _hv, size, kind = _OBJ.unpack_from(buf, pos)
            if sig != b"LOBJ" or size < _OBJ.size or pos + size > len(buf):
                return
            if kind == _LOG_CONTAINER and size >= _OBJ.size + _CONTAINER.size:
                method, declared = _CONTAINER.unpack_from(buf, pos + _OBJ.size)
                if method == 2:  # zlib; 0 is stored, which inflates nothing
                    data = buf[pos + _OBJ.size + _CONTAINER.size:pos + size]
                    total += _inflate_bounded(path, data, declared, f"BLF log container at byte {pos}")
                    MAX_INFLATED.check(path, total, "the log containers of the file inflate to (at least)")
            pos += size + size % 4
