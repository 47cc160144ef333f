"""hevval on third-party real files that PyPI packages ship (not in ../shared).

Usage::

    pip download --no-deps --no-binary :all: -d /tmp/foreign opendbc cantools canmatrix python-can mcap
    pip download --no-deps --no-binary asammdf -d /tmp/foreign asammdf   # its build deps as wheels
    (cd /tmp/foreign && for f in *.tar.gz; do tar xzf $f; done)
    python benchmarks/foreign_files.py /tmp/foreign [--frames 16] [--seed 0] [--verbose]

For every ``*.dbc`` under the folders: load it with hevval's loader
(:func:`hevval.ingest.candecode.load_dbcs`) and with cantools (strict and
not).  For every DBC hevval loads, decode seeded random frames of every
message with hevval's vectorised decoder and with ``cantools.Message.decode``
frame by frame (``decode_choices=False``, the same cantools message
objects hevval loaded, so this compares the decoders) and count the signal values that
differ (presence or value; must be 0).  A DBC hevval refuses must raise a
one-line :class:`~hevval.core.errors.HevvalInputError` (the CLI's exit 2), never
anything else.  Multiplexers are set to ids the DBC lists in half of the
frames so multiplexed signals are exercised, not only refused.

For every CAN log (``.asc .blf .trc .log .mf4``) ``hevval inspect`` runs
in-process through the CLI (typer's runner); for every ``.mcap`` the MCAP reader runs: each
must end with exit 0 or a clean exit 2 (one line, no traceback).

Prints counts (files, loaded, refused by reason, signals compared,
differences, crashes) and the wall time.  The files stay where they are;
nothing is written.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
import traceback
from collections import Counter
from pathlib import Path

import numpy as np

LOGS = (".asc", ".blf", ".trc", ".log", ".mf4")


def _files(roots, suffixes):
    out = []
    for r in roots:
        for dirpath, _, names in os.walk(r):
            out += [Path(dirpath) / n for n in names if n.lower().endswith(suffixes)]
    return sorted(out)


def _reason(what: str) -> str:
    """A short bucket for a refusal message (numbers, names and positions removed)."""
    w = what.split(": ", 1)[1] if what.startswith("/") else what
    w = re.sub(r"'[^']*'", "'…'", w)
    w = re.sub(r"\b(line|column) \d+", r"\1 N", w)
    w = re.sub(r"0x[0-9A-Fa-f]+|\d+", "N", w)
    return w[:90]


# ----------------------------------------------------------------------------- frames
def _set_bits(data: np.ndarray, sig, raw: int) -> None:
    """Write ``raw`` into every row of ``data`` at ``sig``'s bits (cantools numbering)."""
    n = sig.length
    if sig.byte_order == "little_endian":
        for k in range(n):
            p = sig.start + k
            bit = (raw >> k) & 1
            data[:, p // 8] = (data[:, p // 8] & ~np.uint8(1 << (p % 8))) | np.uint8(bit << (p % 8))
    else:
        msb = (sig.start // 8) * 8 + (7 - sig.start % 8)
        for k in range(n):
            q = msb + k
            bit = (raw >> (n - 1 - k)) & 1
            b, m = q // 8, 7 - q % 8
            data[:, b] = (data[:, b] & ~np.uint8(1 << m)) | np.uint8(bit << m)


def _frames_for(msg, rng, n: int) -> np.ndarray:
    """``n`` random payloads of the message's length; in half of them every
    multiplexer (parents first) holds an id one of its signals uses."""
    data = rng.integers(0, 256, size=(n, max(int(msg.length), 1)), dtype=np.uint8)
    half = data[n // 2:]
    for s in msg.signals:
        if not s.is_multiplexer:
            continue
        ids = sorted({i for c in msg.signals if c.multiplexer_signal == s.name for i in (c.multiplexer_ids or ())})
        if not ids or s.is_float:
            continue
        for row in range(half.shape[0]):
            val = ids[rng.integers(len(ids))]
            raw = round((val - s.offset) / s.scale) if s.scale else 0
            raw &= (1 << s.length) - 1
            _set_bits(half[row:row + 1], s, int(raw))
    return data


def _same(a, b) -> bool:
    a, b = float(a), float(b)
    return a == b or (a != a and b != b)


def compare_message(msg, rng, n: int) -> tuple[int, int]:
    """(signal values compared, values differing, signals cantools cannot decode) for ``n`` random frames of ``msg``."""
    from hevval.ingest.candecode import DbcSet, Frames, decode

    data = _frames_for(msg, rng, n)
    key = (msg.frame_id, bool(msg.is_extended_frame))
    one = DbcSet(["x.dbc"], [msg], {key: msg}, {}, {msg.name: "x.dbc"})
    fr = Frames(np.arange(n, dtype=float), np.full(n, msg.frame_id), np.full(n, key[1]), np.zeros(n),
                np.full(n, data.shape[1]), data)
    res = decode(fr, one, transport=False)
    got = {}
    r = next(iter(res.messages.values()), None)
    if r is not None:
        for name, s in r.signals.items():
            got[name] = dict(zip(s.t.astype(int).tolist(), s.v.tolist()))
    # cantools decodes a multiplexed signal only under a multiplexer it flags as one
    # ("M"); a DBC naming it by SG_MUL_VAL_ alone gets those signals from hevval only
    by_name = {s.name: s for s in msg.signals}
    skip = {s.name for s in msg.signals
            if s.multiplexer_signal and not getattr(by_name.get(s.multiplexer_signal), "is_multiplexer", True)}
    compared = differ = 0
    for i in range(n):
        try:
            ref = msg.decode(bytes(data[i]), decode_choices=False, scaling=True)
        except Exception:
            ref = {}
        for s in msg.signals:
            if s.name in skip:
                continue
            h = got.get(s.name, {}).get(i)
            c = ref.get(s.name)
            if h is None and c is None:
                continue
            compared += 1
            if h is None or c is None or not _same(h, c):
                differ += 1
    return compared, differ, len(skip)


# ----------------------------------------------------------------------------- DBCs
def run_dbcs(paths, n_frames: int, seed: int, verbose: bool) -> dict:
    import logging

    import cantools

    from hevval.core.errors import HevvalInputError
    from hevval.ingest.candecode import load_dbcs
    from hevval.core.units import UnitError, normalize

    logging.getLogger("cantools").setLevel(logging.ERROR)
    st = Counter()
    refused, crashes, diffs, units_unknown = Counter(), [], [], Counter()
    for p in paths:
        st["files"] += 1
        for strict, key in ((True, "cantools_strict"), (False, "cantools_lenient")):
            try:
                cantools.database.load_file(p, database_format="dbc", strict=strict)
                st[key] += 1
            except Exception:
                pass
        try:
            dbcs = load_dbcs(p)
        except HevvalInputError as e:
            if "\n" in str(e):
                crashes.append((p, "multi-line error: " + repr(str(e)[:120])))
            refused[_reason(str(e))] += 1
            if verbose:
                print(f"  refused {p}: {e}")
            continue
        except Exception as e:
            crashes.append((p, f"{type(e).__name__}: {e}"[:200]))
            if verbose:
                traceback.print_exc()
            continue
        st["loaded"] += 1
        for m in dbcs.messages:
            for sig in m.signals:
                if sig.unit and sig.unit.strip():
                    st["units"] += 1
                    try:
                        normalize(sig.unit)
                        st["units_known"] += 1
                    except UnitError:
                        units_unknown[sig.unit] += 1
        st["repaired_files"] += bool(getattr(dbcs, "notes", None))
        st["dropped_signals"] += len(getattr(dbcs, "dropped", {}))
        rng = np.random.default_rng([seed, st["files"]])
        for msg in dbcs.messages:
            st["messages"] += 1
            try:
                c, d, k = compare_message(msg, rng, n_frames)
                st["cantools_unflagged_mux_signals"] += k
            except Exception as e:
                crashes.append((p, f"decode {msg.name}: {type(e).__name__}: {e}"[:200]))
                if verbose:
                    traceback.print_exc()
                continue
            st["signals_compared"] += c
            st["differences"] += d
            if d:
                diffs.append((p, msg.name, d))
    return {"stats": st, "refused": refused, "crashes": crashes, "diffs": diffs, "units_unknown": units_unknown}


# ----------------------------------------------------------------------------- logs
def _cli(args) -> tuple[int, str]:
    """Run the hevval command in-process as a user would; (exit code, its messages)."""
    from typer.testing import CliRunner

    from hevval.cli import app

    r = CliRunner().invoke(app, args)
    err = getattr(r, "stderr", "") if r.exit_code else ""
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        err += "\nTraceback: " + repr(r.exception)
    return r.exit_code, err or (r.output if r.exit_code else "")


def run_logs(paths, verbose: bool) -> dict:
    st, crashes, why = Counter(), [], Counter()
    for p in paths:
        st["logs"] += 1
        code, err = _cli(["inspect", str(p)])
        lines = [ln for ln in err.strip().splitlines() if ln.strip()]
        clean2 = code == 2 and len(lines) == 1 and "Traceback" not in err
        if code == 0:
            st["inspect_ok"] += 1
        elif clean2:
            st["inspect_exit2"] += 1
            why[_reason(lines[0])] += 1
        else:
            crashes.append((p, f"exit {code}: {' | '.join(lines)[:200]}"))
        if verbose:
            print(f"  {code} {p.name} {lines[:1]}")
    return {"stats": st, "crashes": crashes, "refused": why}


def run_mcaps(paths, verbose: bool) -> dict:
    from hevval.core.errors import HevvalInputError
    from hevval.ingest import mcap

    st, crashes, why = Counter(), [], Counter()
    for p in paths:
        st["mcaps"] += 1
        try:
            mcap.read_raw(p) if hasattr(mcap, "read_raw") else mcap.read(p)
            st["mcap_ok"] += 1
        except HevvalInputError as e:
            st["mcap_exit2"] += 1
            why[_reason(str(e))] += 1
        except Exception as e:
            crashes.append((p, f"{type(e).__name__}: {e}"[:200]))
    return {"stats": st, "crashes": crashes, "refused": why}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("roots", nargs="+", help="folders with the unpacked packages")
    ap.add_argument("--frames", type=int, default=16, help="random frames per message")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--verbose", action="store_true")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    dbc = run_dbcs(_files(a.roots, (".dbc",)), a.frames, a.seed, a.verbose)
    t1 = time.perf_counter()
    logs = run_logs(_files(a.roots, LOGS), a.verbose)
    mc = run_mcaps(_files(a.roots, (".mcap",)), a.verbose)
    t2 = time.perf_counter()
    s = dbc["stats"]
    print(f"DBC files {s['files']}: hevval loads {s['loaded']}, cantools strict {s['cantools_strict']}, "
          f"cantools strict=False {s['cantools_lenient']}; refused {sum(dbc['refused'].values())}")
    for why, k in dbc["refused"].most_common():
        print(f"  {k:4d} refused: {why}")
    print(f"repaired on load {s['repaired_files']} files; signals dropped as undecodable {s['dropped_signals']}")
    print(f"signals under a multiplexer cantools does not flag (only hevval decodes, not compared): "
          f"{s['cantools_unflagged_mux_signals']}")
    print(f"messages {s['messages']}, signal values compared {s['signals_compared']}, "
          f"differences {s['differences']} in {len(dbc['diffs'])} messages")
    for p, m, d in dbc["diffs"][:20]:
        print(f"  differ: {p} {m}: {d}")
    print(f"signal units in loaded DBCs {s['units']}: understood {s['units_known']}; most common others: "
          + ", ".join(f"{u!r} {k}" for u, k in dbc["units_unknown"].most_common(12)))
    ls = logs["stats"]
    print(f"CAN logs {ls['logs']}: inspect exit 0 {ls['inspect_ok']}, clean exit 2 {ls['inspect_exit2']}")
    for why, k in logs["refused"].most_common():
        print(f"  {k:4d} exit 2: {why}")
    ms = mc["stats"]
    print(f"MCAP files {ms['mcaps']}: read {ms['mcap_ok']}, clean exit 2 {ms['mcap_exit2']}")
    crashes = dbc["crashes"] + logs["crashes"] + mc["crashes"]
    print(f"crashes {len(crashes)}")
    for p, what in crashes[:30]:
        print(f"  CRASH {p}: {what}")
    print(f"time: DBCs {t1 - t0:.1f} s, logs+MCAP {t2 - t1:.1f} s, total {t2 - t0:.1f} s "
          f"(load average {os.getloadavg()[0]:.1f})")
    return 1 if crashes or s["differences"] else 0


if __name__ == "__main__":
    sys.exit(main())
