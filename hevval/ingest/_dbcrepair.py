"""Repairs for DBC files as other labs write them, so one slip does not refuse a whole file.

Two layers, both recorded as notes (never silent):

* :func:`repair_text` fixes the DBC text when cantools refuses it for a slip
  CANdb++ and most tools accept: a message ID wider than 11 bits written
  without the extended flag (bit 31) is taken as the 29-bit ID it must be,
  and ``VAL_`` / ``SIG_VALTYPE_`` entries left behind for signals the file no
  longer defines are dropped.
* :func:`undecodable` finds the signals of a loaded message that cannot be
  decoded from a frame of the message's length (wider than 64 bits, beyond
  the message's bytes, or overlapping another signal that can be present in
  the same frame).  cantools fails *every* frame of such a message; hevval
  drops only those signals (:func:`drop`), so the others decode and the bad
  ones are never read as zero padding.
"""

from __future__ import annotations

import re

# keywords whose next token is a message ID (in BO_, CM_ BO_/SG_, BA_ ... BO_/SG_, VAL_, ...)
_ID_REF = re.compile(r"\b(BO_|SG_|VAL_|SIG_VALTYPE_|SG_MUL_VAL_|BO_TX_BU_|SIG_GROUP_)([ \t]+)(\d+)\b")
_BO = re.compile(r"^[ \t]*BO_[ \t]+(\d+)[ \t]+(\w+)[ \t]*:", re.M)
_SG = re.compile(r"^[ \t]*SG_[ \t]+(\w+)")
_VAL = re.compile(r"^[ \t]*(VAL_|SIG_VALTYPE_)[ \t]+(\d+)[ \t]+(\w+)[^;]*;[ \t]*\r?\n?", re.M)
EXT_FLAG = 0x80000000


def repair_text(text: str) -> tuple[str, list[str]]:
    """(repaired DBC text, notes saying what was changed); the text unchanged and no notes if nothing was."""
    notes: list[str] = []
    fix = {}
    for m in _BO.finditer(text):
        fid = int(m.group(1))
        if 0x7FF < fid < (1 << 29):  # no flag, wider than 11 bits: only a 29-bit ID makes sense
            fix[fid] = fid | EXT_FLAG
            notes.append(f"message '{m.group(2)}': ID 0x{fid:X} is wider than 11 bits but not marked "
                         "extended; read as a 29-bit ID")
    if fix:
        text = _ID_REF.sub(lambda m: m.group(1) + m.group(2) + str(fix.get(int(m.group(3)), m.group(3))), text)
    defined = _defined_signals(text)

    def keep(m):
        if (int(m.group(2)), m.group(3)) in defined:
            return m.group(0)
        notes.append(f"{m.group(1)} entry for signal '{m.group(3)}' of message ID {m.group(2)}, which the "
                     "file does not define: ignored")
        return ""

    text = _VAL.sub(keep, text)
    return text, notes


def _defined_signals(text: str) -> set[tuple[int, str]]:
    out, fid = set(), None
    for line in text.splitlines():
        b = _BO.match(line)
        if b:
            fid = int(b.group(1))
            continue
        s = _SG.match(line)
        if s and fid is not None:
            out.add((fid, s.group(1)))
        elif line.strip() and not s:
            fid = None if not line[:1].isspace() else fid
    return out


def _bits(sig) -> set[int]:
    """Bit positions of a signal, counted from byte 0's LSB (little endian) or MSB (big endian) alike:
    ``byte * 8 + bit`` with bit 0 the byte's LSB, as cantools numbers ``start``."""
    if sig.byte_order == "little_endian":
        return set(range(sig.start, sig.start + sig.length))
    msb = (sig.start // 8) * 8 + (7 - sig.start % 8)  # sequential position from byte 0's MSB
    return {(q // 8) * 8 + 7 - q % 8 for q in range(msb, msb + sig.length)}


def _coexist(a, b) -> bool:
    """Can signals ``a`` and ``b`` be present in the same frame?"""
    ma, mb = a.multiplexer_signal, b.multiplexer_signal
    if ma is None or mb is None or not a.multiplexer_ids or not b.multiplexer_ids:
        return True
    if ma != mb:
        return False  # different (nested) multiplexers: not decidable from the layout; trust the file
    return bool(set(a.multiplexer_ids) & set(b.multiplexer_ids))


def undecodable(msg) -> dict[str, str]:
    """Signal name -> why it cannot be decoded from a frame of ``msg.length`` bytes."""
    bad: dict[str, str] = {}
    bits = {}
    for s in msg.signals:
        if not 1 <= s.length <= 64:
            bad[s.name] = f"{s.length} bits wide (at most 64)" if s.length > 64 else f"{s.length} bits wide"
            continue
        b = _bits(s)
        if min(b) < 0:
            bad[s.name] = f"starts before bit 0 ({s.length} bits from bit {s.start})"
            continue
        if max(b) >= 8 * msg.length:
            bad[s.name] = f"ends at bit {max(b)}, beyond the message's {msg.length} bytes"
            continue
        bits[s.name] = (s, b)
    items = list(bits.values())
    for i, (a, ba) in enumerate(items):
        for b, bb in items[i + 1:]:
            if ba & bb and _coexist(a, b):
                bad.setdefault(a.name, f"overlaps signal '{b.name}'")
                bad.setdefault(b.name, f"overlaps signal '{a.name}'")
    # a multiplexed signal whose multiplexer is gone cannot be placed either
    changed = True
    while changed:
        changed = False
        for s in msg.signals:
            if s.name not in bad and s.multiplexer_signal in bad:
                bad[s.name] = f"its multiplexer '{s.multiplexer_signal}' cannot be decoded"
                changed = True
    return bad


def drop(msg, names) -> None:
    """Remove the signals ``names`` from the cantools message ``msg`` (codecs rebuilt)."""
    names = set(names)
    msg.signals[:] = [s for s in msg.signals if s.name not in names]
    msg.refresh(strict=False)
