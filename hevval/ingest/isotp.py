"""ISO-TP (ISO 15765-2) reassembly of diagnostic responses (UDS service 0x22,
OBD2 modes 01/09) into virtual frames the DBC decoder reads like any other.

Frame types, by the high nibble of the first byte (the PCI):

* 0 single frame (SF): length in the low nibble, payload from byte 1; on
  CAN FD a low nibble of 0 escapes to an 8-bit length in byte 1, payload
  from byte 2.
* 1 first frame (FF): 12-bit length ``(b0 & 0xF) << 8 | b1``, payload from
  byte 2; a 12-bit length of 0 escapes to a 32-bit big-endian length in bytes
  2..5, payload from byte 6 (CAN FD).
* 2 consecutive frame (CF): sequence number in the low nibble, 1, 2, ...,
  0xF, then 0x0, 0x1 ...; payload from byte 1.
* 3 flow control (FC): sent by the receiver; recognised and skipped.

Bytes after the announced length (padding, 0xAA/0x55/0xCC...) are ignored.

Stamping rule: a reassembled response is stamped at the time of its *first*
frame (SF or FF), the moment the ECU began to answer; its last consecutive
frame can be tens of ms later (separation time from the flow control).

A response is *broken* and dropped, counted per reason, when a consecutive
frame has the wrong sequence number (lost or reordered frame), when a new
SF/FF arrives before it completed, when the log ends before it completed, or
when its first frame announces more than 4095 bytes (the 12-bit ISO-TP
limit) and more than the DBC message at the response ID holds (a 32-bit CAN
FD length must not size a buffer).  A response longer than its DBC message
but within that limit is complete: the decoder reads the bytes the DBC
declares, as cantools does, and says so.  Consecutive frames with no
response in progress are counted as ``stray_cf``.

Reassembly is one compiled loop over the frames of the response IDs only (a
small part of a log), one state per (bus, response ID) stream.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

try:  # numba is a dependency; the fallback keeps reassembly usable without a compiler
    import numba

    _njit = numba.njit(cache=True, nogil=True)
except Exception:  # pragma: no cover
    def _njit(f):
        return f

#: per-stream counters, in the order the kernel fills them
COUNTERS = ("responses", "seq_gap", "interrupted", "cut_off", "too_long", "stray_cf", "flow_control", "invalid")
BROKEN = ("seq_gap", "interrupted", "cut_off", "too_long")


@dataclass
class PairStats:
    """Counts of one request/response pair on one bus (see :data:`COUNTERS`)."""

    bus: str
    request: int | None  # request ID when known (from the pair), else None
    response: int
    ext: bool
    counts: dict[str, int]
    dids: dict[str, int] = field(default_factory=dict)  # "0x62 0x0101" / "0x41 0x0C" -> responses

    @property
    def responses(self) -> int:
        return self.counts["responses"]

    @property
    def broken(self) -> int:
        return sum(self.counts[k] for k in BROKEN)

    @property
    def label(self) -> str:
        from hevval.ingest.candecode import id_label

        req = "?" if self.request is None else id_label(self.request, self.ext)
        return f"{self.bus}:{req}->{id_label(self.response, self.ext)}"


@_njit
def _kernel(stream, data, length, maxlen, scratch, flat, out_row, out_len, out_off, counts):
    """Reassemble the frames (time order) of all streams.

    stream[i] : stream index of frame i; data/length : its bytes;
    maxlen[s] : most bytes a response of stream s may announce; scratch[s] :
    the response in progress on stream s.  A completed response is appended
    to ``flat`` (never longer than all frame bytes: every byte comes from one
    frame) and out_row/out_len/out_off get its first frame, length and offset
    in ``flat``, in order of completion; counts[s, k] see COUNTERS.  Returns
    the number of complete responses.
    """
    ns = maxlen.size
    busy = np.zeros(ns, np.bool_)  # a response in progress
    need = np.zeros(ns, np.int64)  # its announced length
    have = np.zeros(ns, np.int64)  # bytes received so far
    sn = np.zeros(ns, np.int64)  # next expected sequence number
    first = np.zeros(ns, np.int64)  # frame index of its first frame
    discard = np.zeros(ns, np.bool_)  # dropping the CFs of a broken response
    nout = 0
    fill = 0
    for i in range(stream.size):
        s = stream[i]
        n = length[i]
        if n == 0:
            counts[s, 7] += 1
            continue
        pci = data[i, 0] >> 4
        if pci == 3:
            counts[s, 6] += 1
            continue
        if pci == 2:
            if not busy[s]:
                if not discard[s]:
                    counts[s, 5] += 1
                continue
            if (data[i, 0] & 0xF) != sn[s]:
                counts[s, 1] += 1  # lost or out-of-order frame: the whole response is unusable
                busy[s] = False
                discard[s] = True
                continue
            take = min(n - 1, need[s] - have[s])
            for k in range(take):
                scratch[s, have[s] + k] = data[i, 1 + k]
            have[s] += take
            sn[s] = (sn[s] + 1) & 0xF
        elif pci == 0 or pci == 1:
            if busy[s]:
                counts[s, 2] += 1  # the previous response never completed
                busy[s] = False
            discard[s] = False
            if pci == 0:
                dl = np.int64(data[i, 0] & 0xF)
                off = 1
                if dl == 0 and n > 8:  # CAN FD escape
                    dl = np.int64(data[i, 1])
                    off = 2
                if dl == 0 or dl > n - off:
                    counts[s, 7] += 1
                    continue
            else:
                dl = (np.int64(data[i, 0] & 0xF) << 8) | np.int64(data[i, 1])
                off = 2
                if dl == 0:  # 32-bit escape (CAN FD)
                    if n < 6:
                        counts[s, 7] += 1
                        continue
                    dl = (np.int64(data[i, 2]) << 24) | (np.int64(data[i, 3]) << 16) | \
                        (np.int64(data[i, 4]) << 8) | np.int64(data[i, 5])
                    off = 6
            if dl > maxlen[s]:
                counts[s, 4] += 1
                discard[s] = True
                continue
            take = min(n - off, dl)
            for k in range(take):
                scratch[s, k] = data[i, off + k]
            busy[s], need[s], have[s], sn[s], first[s] = True, dl, take, 1, i
        else:
            counts[s, 7] += 1
            continue
        if busy[s] and have[s] >= need[s]:
            for k in range(need[s]):
                flat[fill + k] = scratch[s, k]
            out_row[nout] = first[s]
            out_len[nout] = need[s]
            out_off[nout] = fill
            fill += need[s]
            nout += 1
            counts[s, 0] += 1
            busy[s] = False
    for s in range(ns):
        if busy[s]:
            counts[s, 3] += 1
    return nout


@_njit
def _fill(flat, off, plen, mat):
    for r in range(off.size):
        for k in range(min(plen[r], mat.shape[1])):
            mat[r, k] = flat[off[r] + k]


@dataclass
class Responses:
    """Complete responses, in order of their first frames (see :func:`reassemble`)."""

    first: np.ndarray  # int64 (m,): index of each response's first frame (its time stamp)
    length: np.ndarray  # int64 (m,): payload length [bytes]
    offset: np.ndarray  # int64 (m,): start of each payload in ``flat``
    flat: np.ndarray  # uint8: the payloads, service byte first, one after the other
    counts: np.ndarray  # int64 (k, len(COUNTERS)) per stream

    def payload(self, r: int) -> bytes:
        return bytes(self.flat[self.offset[r]:self.offset[r] + self.length[r]])

    def matrix(self, rows: np.ndarray | None = None, width: int | None = None) -> np.ndarray:
        """The payloads of ``rows`` (default all) as a zero-padded (m, width) matrix."""
        rows = np.arange(self.first.size) if rows is None else rows
        if width is None:
            width = int(self.length[rows].max()) if rows.size else 0
        mat = np.zeros((rows.size, width), dtype=np.uint8)
        _fill(self.flat, self.offset[rows], self.length[rows], mat)
        return mat


def reassemble(stream, data, length, maxlen) -> Responses:
    """Reassemble the responses of ISO-TP streams.

    Parameters
    ----------
    stream : int64 (n,)  stream index 0..k-1 of each frame (a (bus, response ID) pair), in time order
    data : uint8 (n, w), length : (n,)  frame bytes and byte counts
    maxlen : int64 (k,)  most bytes a response of each stream may announce [bytes]
    """
    stream = np.ascontiguousarray(stream, dtype=np.int64)
    maxlen = np.ascontiguousarray(maxlen, dtype=np.int64)
    data = np.ascontiguousarray(data, dtype=np.uint8)
    length = np.ascontiguousarray(length, dtype=np.int64)
    if data.shape[1] < 6:  # every byte the kernel reads exists
        data = np.concatenate([data, np.zeros((data.shape[0], 6 - data.shape[1]), np.uint8)], axis=1)
    length = np.minimum(length, data.shape[1])
    counts = np.zeros((maxlen.size, len(COUNTERS)), dtype=np.int64)
    starts = int(np.count_nonzero(data[:, 0] >> 4 <= 1))
    scratch = np.zeros((maxlen.size, int(maxlen.max()) if maxlen.size else 0), dtype=np.uint8)
    flat = np.zeros(int(length.sum()), dtype=np.uint8)
    first, plen, off = (np.zeros(starts, dtype=np.int64) for _ in range(3))
    m = _kernel(stream, data, length, maxlen, scratch, flat, first, plen, off, counts)
    # completion order is not start order across interleaved streams: sort by first frame
    o = np.argsort(first[:m], kind="stable")
    return Responses(first[o], plen[o], off[o], flat, counts)


def service_codes(resp: Responses) -> np.ndarray:
    """Per response ``service << 16 | identifier``: the DID of a UDS 0x62
    response, the PID of OBD2 0x41/0x49, the rejected service of a negative
    response 0x7F; bit 24 set when the service carries no identifier."""
    p = resp.matrix(width=3).astype(np.int64)
    plen = resp.length
    svc = p[:, 0]
    did = np.where((svc == 0x62) & (plen >= 3), p[:, 1] << 8 | p[:, 2], -1)
    pid = np.where(np.isin(svc, (0x41, 0x49, 0x7F)) & (plen >= 2), p[:, 1], -1)
    ident = np.where(did >= 0, did, pid)
    return np.where(ident >= 0, svc << 16 | ident, (svc << 16) | (1 << 24))


# ----------------------------------------------------------------------------- pairs
DEFAULT_REQUESTS = range(0x7E0, 0x7E8)  # OBD2/UDS physical requests; response = request + 8
MAX_12BIT = 4095


def _attr(msg, names) -> str | None:
    attrs = getattr(getattr(msg, "dbc", None), "attributes", None) or {}
    for n in names:
        a = attrs.get(n)
        if a is not None:
            return str(a.value)
    return None


def marked_response(msg) -> bool:
    """True when the DBC marks ``msg`` as an ISO-TP diagnostic response:
    ``DiagResponse`` = Yes/1, or a transport-protocol attribute
    (``TransportProtocolType``, ``TpType``...) naming ISO 15765 / ISO-TP."""
    v = _attr(msg, ("DiagResponse",))
    if v is not None and v.strip().lower() in ("1", "yes", "true"):
        return True
    v = _attr(msg, ("TransportProtocolType", "TpType", "TPType", "TransportProtocol"))
    return v is not None and any(k in v.upper().replace("-", "").replace(" ", "") for k in ("15765", "ISOTP"))


def pairs_for(dbcs, declared=()) -> dict[tuple[int, bool], tuple[int | None, int]]:
    """Response streams to reassemble: ``(response ID, extended) -> (request ID
    or None, most bytes a response may announce)``.

    From, in this order: the DBC's marked responses (:func:`marked_response`),
    the mapping's ``[can.isotp] pairs`` (``declared``, (request, response)
    tuples), and the default 0x7E0..0x7E7 -> +8.  The default applies only
    when the DBC has a message at the response ID that is longer than 8
    bytes: a message of <= 8 bytes there is the common OBD2 DBC layout that
    describes the raw frame with its PCI byte first, decoded frame by frame.
    The byte limit is 4095 (the 12-bit length of classic ISO-TP), or the DBC message's
    length where it is longer: a vendor's DBC that declares 61 bytes for an ECU that answers
    62 must not lose the answers (the declared bytes are decoded).
    """
    out: dict[tuple[int, bool], tuple[int | None, int]] = {}

    def limit(rid, ext):
        from hevval.ingest.candecode import _resolve

        m = _resolve(dbcs, rid, ext)  # by ID, or by PGN for a J1939 DBC (0x18DAF1xx responses)
        return max(int(m.length), MAX_12BIT) if m is not None else MAX_12BIT

    for (rid, ext), m in dbcs.by_id.items():
        if marked_response(m):
            req = rid - 8 if not ext and 0x7E8 <= rid <= 0x7EF else None
            out[(rid, ext)] = (req, max(int(m.length), MAX_12BIT))
    for req, rid in declared:
        ext = rid > 0x7FF or req > 0x7FF
        out[(rid, ext)] = (req, limit(rid, ext))
    for req in DEFAULT_REQUESTS:
        key = (req + 8, False)
        m = dbcs.by_id.get(key)
        if key not in out and m is not None and int(m.length) > 8:
            out[key] = (req, max(int(m.length), MAX_12BIT))
    return out


def service_label(code: int) -> str:
    """``0x62 0x0101`` (UDS read data by identifier + DID), ``0x41 0x0C``
    (OBD2 mode 01 + PID), ``0x7F 0x22`` (negative response to 0x22), else the
    service byte alone (see :func:`service_codes`)."""
    svc, ident = (code >> 16) & 0xFF, code & 0xFFFF
    if code >> 24:
        return f"0x{svc:02X}"
    return f"0x62 0x{ident:04X}" if svc == 0x62 else f"0x{svc:02X} 0x{ident:02X}"
