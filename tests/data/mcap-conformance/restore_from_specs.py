"""Rebuild the conformance ``.mcap`` files that arrived as Git LFS pointers.

The shared copy of foxglove/mcap ``tests/conformance/data`` holds each
``.mcap`` as a Git LFS pointer (``oid sha256:...``, ``size``), not the bytes.
Every ``.json`` beside it is the writer spec of that file: a conforming writer
given its records and feature list must produce the file byte for byte.  This
script does that with ``mcap.writer.Writer`` and replaces a pointer only when
the result has exactly the pointer's size and SHA-256, so a restored file *is*
the upstream file.  The ``pad`` variants (extra bytes appended to records) are
made by upstream's own record builder, which the Python writer cannot
reproduce; they stay pointers and the conformance test skips them by name.

Run: ``python tests/data/mcap-conformance/restore_from_specs.py``
"""

from __future__ import annotations

import hashlib
import io
import json
import sys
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


def main() -> int:
    restored = left = mismatched = 0
    for mcap in sorted(HERE.glob("*/*.mcap")):
        ptr = pointer(mcap)
        if ptr is None:
            continue
        data = build(json.loads(mcap.with_suffix(".json").read_text()))
        if len(data) == ptr[1] and hashlib.sha256(data).hexdigest() == ptr[0]:
            mcap.write_bytes(data)
            restored += 1
        elif "-pad" in mcap.stem:
            left += 1
        else:
            mismatched += 1
            print(f"mismatch: {mcap.relative_to(HERE)}", file=sys.stderr)
    print(f"restored {restored}, pad pointers left {left}, mismatched {mismatched}")
    return 1 if mismatched else 0


if __name__ == "__main__":
    sys.exit(main())
