"""Rebuild the conformance ``.mcap`` files that arrived as Git LFS pointers.

The shared copy of foxglove/mcap ``tests/conformance/data`` holds each
``.mcap`` as a Git LFS pointer (``oid sha256:...``, ``size``), not the bytes.
Every ``.json`` beside it is the writer spec of that file: a conforming writer
given its records and feature list must produce the file byte for byte.  This
script does that with ``mcap.writer.Writer`` and replaces a pointer only when
the result has exactly the pointer's size and SHA-256, so a restored file *is*
the upstream file.  The ``pad`` variants (extra bytes appended to records) are
made by upstream's TypeScript record builder, which the Python writer cannot
reproduce; :func:`pad` rebuilds each from its restored non-``pad`` sibling by
appending that builder's 3 padding bytes (``01 ff ff``) to every record type
it pads and recomputing every offset, length and CRC, and the result is again
kept only if it matches the pointer's size and SHA-256.

Run: ``python tests/data/mcap-conformance/restore_from_specs.py``
"""

from __future__ import annotations

import hashlib
import io
import json
import struct
import sys
import zlib
from pathlib import Path

HERE = Path(__file__).parent


def pointer(path: Path) -> tuple[str, int] | None:
    text = path.read_bytes()
    if not text.startswith(b"version https://git-lfs"):
        return None
    fields = dict(line.split(" ", 1) for line in text.decode().splitlines() if " " in line)
    return fields["oid"].removeprefix("sha256:"), int(fields["size"])


def build(spec: dict) -> bytes:
    from mcap.writer import CompressionType, IndexType, Writer

    feats = set(spec["meta"]["variant"]["features"])
    index = IndexType.NONE
    for flag, kind in (("ax", IndexType.ATTACHMENT), ("chx", IndexType.CHUNK),
                       ("mx", IndexType.MESSAGE), ("mdx", IndexType.METADATA)):
        if flag in feats:
            index |= kind
    out = io.BytesIO()
    w = Writer(out, index_types=index, compression=CompressionType.NONE,
               repeat_channels="rch" in feats, repeat_schemas="rsh" in feats,
               use_chunking="ch" in feats, use_statistics="st" in feats,
               use_summary_offsets="sum" in feats, enable_crcs=True, enable_data_crcs=True)
    schemas, topics = set(), set()
    for rec in spec["records"]:
        f = dict(rec["fields"])
        kind = rec["type"]
        if kind == "Header":
            w.start(f["profile"], f["library"])
        elif kind == "Schema" and f["name"] not in schemas:
            schemas.add(f["name"])
            w.register_schema(f["name"], f["encoding"], bytes(int(b) for b in f["data"]))
        elif kind == "Channel" and f["topic"] not in topics:
            topics.add(f["topic"])
            w.register_channel(f["topic"], f["message_encoding"], int(f["schema_id"]), f["metadata"])
        elif kind == "Message":
            w.add_message(int(f["channel_id"]), int(f["log_time"]), bytes(int(b) for b in f["data"]),
                          int(f["publish_time"]), int(f["sequence"]))
        elif kind == "Attachment":
            w.add_attachment(int(f["create_time"]), int(f["log_time"]), f["name"], f["media_type"],
                             bytes(int(b) for b in f["data"]))
        elif kind == "Metadata":
            w.add_metadata(f["name"], f["metadata"])
    w.finish()
    return out.getvalue()


PAD = b"\x01\xff\xff"
#: record types upstream's builder pads (not Footer, Message, Chunk, DataEnd)
PADDED = {0x01, 0x03, 0x04, 0x07, 0x08, 0x09, 0x0A, 0x0B, 0x0C, 0x0D, 0x0E}


def _records(buf: bytes, pos: int, end: int):
    while pos < end:
        op, ln = struct.unpack_from("<BQ", buf, pos)
        yield pos, op, buf[pos + 9:pos + 9 + ln]
        pos += 9 + ln
        if op == 0x02:
            return


def _rec(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


def _str_end(body: bytes, p: int) -> int:
    return p + 4 + struct.unpack_from("<I", body, p)[0]


def pad(plain: bytes) -> bytes:
    """The ``pad`` variant of a conformance file: same records, padded."""
    out = bytearray(plain[:8])
    new_at: dict[int, int] = {}  # old record offset -> new record offset
    new_len: dict[int, int] = {}  # old record offset -> new record length
    data_end = None
    for pos, op, body in _records(plain, 8, len(plain) - 8):
        new_at[pos] = len(out)
        # A Chunk keeps its bytes (upstream's chunk builder pads nothing inside it),
        # so message indexes, which point into it, keep theirs too.
        if op == 0x08:  # ChunkIndex
            t0, t1, start, _ln, n = struct.unpack_from("<QQQQI", body, 0)
            offs = [struct.unpack_from("<HQ", body, 36 + 10 * i) for i in range(n // 10)]
            p = 36 + n
            p2 = _str_end(body, p + 8)
            comp = body[p + 8:p2]
            mi_len = sum(new_len[o] for _c, o in offs)
            offs = [(c, new_at[o]) for c, o in offs]
            size = new_len[start] - 9 - (28 + len(comp) + 8)
            body = (struct.pack("<QQQQI", t0, t1, new_at[start], new_len[start], n)
                    + b"".join(struct.pack("<HQ", c, o) for c, o in offs)
                    + struct.pack("<Q", mi_len) + comp + struct.pack("<QQ", size, size))
        elif op in (0x0A, 0x0D):  # AttachmentIndex / MetadataIndex: offset, length first
            o, _ln = struct.unpack_from("<QQ", body, 0)
            body = struct.pack("<QQ", new_at[o], new_len[o]) + body[16:]
        elif op == 0x0E:  # SummaryOffset: a group of records
            g_op, g_start, g_len = struct.unpack_from("<BQQ", body, 0)
            end = g_start + g_len
            g_new = new_at[g_start]
            body = struct.pack("<BQQ", g_op, g_new, _new_pos(new_at, new_len, end) - g_new)
        elif op == 0x0F:  # DataEnd: CRC of everything before it
            (crc,) = struct.unpack_from("<I", body, 0)
            body = struct.pack("<I", zlib.crc32(out) if crc else 0)
            data_end = pos
        elif op == 0x02:  # Footer
            s_start, so_start, crc = struct.unpack_from("<QQI", body, 0)
            footer = struct.pack("<BQQQ", 0x02, 20, new_at[s_start] if s_start else 0,
                                 new_at[so_start] if so_start else 0)
            summary_begin = new_at[s_start] if s_start else new_at[data_end] + 13
            crc = zlib.crc32(bytes(out[summary_begin:]) + footer) if crc else 0
            out += footer + struct.pack("<I", crc)
            new_len[pos] = 29
            continue
        if op in PADDED:
            body += PAD
        rec = _rec(op, body)
        new_len[pos] = len(rec)
        out += rec
    return bytes(out + plain[-8:])


def _new_pos(new_at: dict, new_len: dict, old_end: int) -> int:
    """New position of the old end of a record group (the end of its last record)."""
    last = max(o for o in new_at if o < old_end)
    return new_at[last] + new_len[last]


def main() -> int:
    restored = left = mismatched = 0
    # plain files first: each pad variant is made from its restored plain sibling
    for mcap in sorted(HERE.glob("*/*.mcap"), key=lambda p: ("-pad" in p.stem, p.name)):
        ptr = pointer(mcap)
        if ptr is None:
            continue
        if "-pad" in mcap.stem:
            plain = mcap.with_name(mcap.name.replace("-pad", ""))
            if pointer(plain) is not None:
                left += 1  # its plain sibling could not be restored
                continue
            data = pad(plain.read_bytes())
        else:
            data = build(json.loads(mcap.with_suffix(".json").read_text()))
        if len(data) == ptr[1] and hashlib.sha256(data).hexdigest() == ptr[0]:
            mcap.write_bytes(data)
            restored += 1
        else:
            mismatched += 1
            print(f"mismatch: {mcap.relative_to(HERE)}", file=sys.stderr)
    print(f"restored {restored}, pad pointers left {left}, mismatched {mismatched}")
    return 1 if mismatched else 0


if __name__ == "__main__":
    sys.exit(main())
