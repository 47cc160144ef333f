"""Signal layouts of a DBC checked when it is loaded, before any frame is decoded.

cantools loads (``strict=False``) signals that cannot be decoded: longer than
64 bits, reaching past the message's length (a far start bit would make the
decoder pad every frame to that byte), or sharing bits with another signal
(silently decoded from the same bits).  Each is a :class:`HevvalInputError`
naming the DBC, message and signal.

Bit positions: a little-endian (Intel) signal occupies ``start .. start +
length - 1`` counted from bit 0 of byte 0; a big-endian (Motorola) one
starts at its most significant bit ``start`` (DBC numbering) and runs down
through each byte and on into the next byte's bit 7 (cantools' convention).
Signals of one multiplexer that are sent under different multiplexer
values may share bits.
"""

from __future__ import annotations

from hevval.errors import HevvalInputError, escape


def _bits(sig) -> list[int]:
    """Positions ``byte * 8 + bit`` (bit 0 = least significant) the signal occupies."""
    if sig.byte_order == "little_endian":
        return list(range(sig.start, sig.start + sig.length))
    msb = (sig.start // 8) * 8 + (7 - sig.start % 8)  # counted from byte 0's most significant bit
    return [(k // 8) * 8 + 7 - k % 8 for k in range(msb, msb + sig.length)]


def _may_share(a, b) -> bool:
    """Signals multiplexed under disjoint values of one multiplexer are never in the same frame."""
    ia, ib = a.multiplexer_ids, b.multiplexer_ids
    if ia is None or ib is None:
        return False
    if a.multiplexer_signal != b.multiplexer_signal:
        return True  # nested multiplexing: not checked
    return not set(ia) & set(ib)


def check_message(path, msg) -> None:
    """Refuse a message with an undecodable signal layout (see the module doc)."""
    where = f"message '{escape(msg.name)}'"
    masks = []
    for sig in msg.signals:
        name = f"{where} signal '{escape(sig.name)}'"
        if not 1 <= sig.length <= 64:
            raise HevvalInputError(path, f"{name} is {sig.length} bits long (1 to 64 can be decoded)")
        if sig.start < 0 or sig.start >= 8 * max(msg.length, 1):
            raise HevvalInputError(path, f"{name} starts at bit {sig.start}, beyond the message's "
                                         f"{msg.length} bytes")
        bits = _bits(sig)
        if min(bits) < 0 or max(bits) >= 8 * msg.length:
            raise HevvalInputError(path, f"{name} ({sig.length} bits from bit {sig.start}, "
                                         f"{sig.byte_order.replace('_', '-')}) reaches beyond the message's "
                                         f"{msg.length} bytes")
        mask = 0
        for b in bits:
            mask |= 1 << b
        for other, omask in masks:
            if mask & omask and not _may_share(sig, other):
                raise HevvalInputError(path, f"{name} overlaps signal '{escape(other.name)}' "
                                             f"(bit {(mask & omask).bit_length() - 1})")
        masks.append((sig, mask))
