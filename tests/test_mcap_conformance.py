"""The low-level MCAP scanner against foxglove/mcap's conformance suite.

For every conformance file whose bytes are present, :func:`iter_messages`
must report every Message record of the ``.json`` expectation, in file order,
with its channel (id and topic), log time, publish time, sequence and bytes.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hevval.ingest._mcap_records import MAGIC, iter_messages

DATA = Path(__file__).parent / "data" / "mcap-conformance"
FILES = sorted(p for p in DATA.glob("*/*.mcap") if p.with_suffix(".json").exists())


def expected_messages(spec: dict) -> list[tuple]:
    topics, out = {}, []
    for rec in spec["records"]:
        f = dict(rec["fields"])
        if rec["type"] == "Channel":
            topics[int(f["id"])] = f["topic"]
        elif rec["type"] == "Message":
            cid = int(f["channel_id"])
            out.append((topics[cid], cid, int(f["log_time"]), int(f["publish_time"]),
                        int(f["sequence"]), bytes(int(b) for b in f["data"])))
    return out


def test_suite_is_present():
    """All 416 files, restored from their LFS pointers (see PROVENANCE.md)."""
    assert len(FILES) == 416
    assert all(p.read_bytes()[:8] == MAGIC for p in FILES)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_every_expected_message(path: Path):
    want = expected_messages(json.loads(path.with_suffix(".json").read_text()))
    assert list(iter_messages(path)) == want


@pytest.mark.parametrize("use_index", [True, False], ids=["indexed", "linear"])
def test_bulk_scan_matches(use_index):
    """The bulk scanner the reader uses (message indexes where present) finds the
    same messages per channel as the record-by-record iterator, on every file."""
    from hevval.ingest._mcap_records import scan

    checked = 0
    for path in FILES:
        want = expected_messages(json.loads(path.with_suffix(".json").read_text()))
        sc = scan(path, use_index=use_index)
        assert sc.message_count == len(want), path.name
        for cid, msgs in sc.messages.items():
            mine = [m for m in want if m[1] == cid]
            assert msgs.log_times().tolist() == [m[2] for m in mine], path.name
            assert msgs.payloads() == [m[5] for m in mine], path.name
        if want:
            assert sc.min_log_time == min(m[2] for m in want)
        checked += 1
    assert checked == 416
