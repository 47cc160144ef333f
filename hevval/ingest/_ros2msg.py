"""ROS 2 message definitions (``ros2msg``) and their CDR encoding, for the flat records hevval writes.

hevval's binary MCAP encoding is the one ROS 2 uses (``message_encoding = "cdr"``,
schema ``encoding = "ros2msg"``): every MCAP tool that reads rosbag2 files --
Foxglove, PlotJuggler, the ``mcap`` CLI and its Python readers with
``mcap-ros2-support`` -- decodes it without a plugin.  A record of ``k`` float64
fields is, after the 4-byte encapsulation header (``00 01 00 00``: plain CDR,
little-endian), the ``k`` numbers themselves: CDR aligns a primitive of ``n``
bytes to a multiple of ``n`` counted from the end of that header, so 8-byte
fields one after another need no padding.  Writing a message is a copy of the
row, reading one a numpy view.

Units travel in the definition, as ROS message definitions document them
(``sensor_msgs/BatteryState``: ``float32 voltage  # Voltage in Volts``), in a
fixed form hevval reads back: ``float64 speed  # [rad/s] crankshaft speed``.

References: ROS 2 interface definition (https://docs.ros.org/en/rolling/Concepts/Basic/About-Interfaces.html);
OMG Common Data Representation, DDS-XTypes 1.3 section 7.4.3 (alignment, encapsulation).
"""

from __future__ import annotations

import re

import numpy as np

#: plain CDR, little-endian, no options: the encapsulation header of every record hevval writes
CDR_LE = b"\x00\x01\x00\x00"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
PACKAGE = "hevval_msgs"

#: fixed-size ROS 2 primitives -> numpy type (little-endian; the byte order of a record comes from its header)
PRIMITIVES = {
    "float64": "f8", "float32": "f4", "int64": "i8", "uint64": "u8", "int32": "i4", "uint32": "u4",
    "int16": "i2", "uint16": "u2", "int8": "i1", "uint8": "u1", "byte": "u1", "char": "u1", "bool": "u1",
}
#: a ROS 2 field name: lower case, digits and single underscores, starting with a letter, not ending in "_"
_FIELD = re.compile(r"[a-z](?:[a-z0-9]|_(?=[a-z0-9]))*")
_UNIT = re.compile(r"#\s*\[([^\]]*)\]\s*(.*)$")
_LINE = re.compile(r"^\s*([A-Za-z][\w/]*)\s+([A-Za-z]\w*)\s*(?:#(.*))?$")


def field_ok(name: str) -> bool:
    """Whether ``name`` can be a field of a ROS 2 message (otherwise its topic is written as JSON)."""
    return bool(_FIELD.fullmatch(name))


def type_name(topic: str, taken: set[str]) -> str:
    """A ROS 2 type name for the messages of ``topic`` (``/engine`` -> ``hevval_msgs/msg/Engine``,
    ``/engine/fuel`` -> ``hevval_msgs/msg/EngineFuel``), unique among ``taken`` (which it joins)."""
    parts = [p for p in re.split(r"[^A-Za-z0-9]+", topic) if p]
    base = "".join(p[:1].upper() + p[1:] for p in parts) or "Record"
    if not base[0].isalpha():
        base = "R" + base
    name, k = base, 2
    while f"{PACKAGE}/msg/{name}" in taken:
        name, k = f"{base}{k}", k + 1
    full = f"{PACKAGE}/msg/{name}"
    taken.add(full)
    return full


def definition(fields: list[tuple[str, str | None, str | None]], title: str = "") -> str:
    """The ``.msg`` text of a record of float64 ``fields``: ``[(name, unit, description)]``.

    A field with a unit reads ``float64 speed  # [rad/s] crankshaft speed``; the unit is the SI
    unit hevval keeps its channels in ("1" for a dimensionless one).  Dotted names
    (``engine.speed``) make nested messages, one per leading part, each defined after the top
    level as ROS 2 tools concatenate definitions (``MSG: hevval_msgs/Engine``); the fields of one
    part must be listed together (a record's bytes follow the definition's order)."""
    groups: dict[str, list] = {}
    top: list = []  # ("field", line) or ("group", name), in order
    for name, unit, description in fields:
        head, dot, rest = name.partition(".")
        note = " ".join(x for x in (f"[{unit}]" if unit else "", description or "") if x)
        line = f"float64 {rest if dot else name}" + (f"  # {note}" if note else "")
        if dot:
            if head not in groups:
                if any(kind == "group" and g == head for kind, g in top):
                    raise ValueError(f"fields of '{head}' are not listed together")
                groups[head] = []
                top.append(("group", head))
            elif top[-1] != ("group", head):
                raise ValueError(f"fields of '{head}' are not listed together")
            groups[head].append(line)
        else:
            top.append(("field", line))
    types = {g: type_name(g, set()).replace("/msg/", "/") for g in groups}
    lines = [f"# {title}"] if title else []
    for kind, item in top:
        lines.append(item if kind == "field" else f"{types[item]} {item}")
    for g, body in groups.items():
        lines += ["=" * 80, f"MSG: {types[g]}", *body]
    return "\n".join(lines) + "\n"


class FlatLayout:
    """The fixed layout of a record whose fields are all fixed-size primitives, nested messages
    of them included (no strings or arrays): numpy field types and byte offsets counted from the
    end of the encapsulation header, with CDR's alignment (each primitive on a multiple of its
    size; a nested message adds no alignment of its own)."""

    def __init__(self, names: list[str], types: list[str], units: dict[str, str]):
        self.names, self.types, self.units = names, types, units
        offsets, pos = [], 0
        for t in types:
            size = np.dtype(PRIMITIVES[t]).itemsize
            pos = (pos + size - 1) // size * size
            offsets.append(pos)
            pos += size
        self.offsets, self.size = offsets, pos

    def decode(self, body: np.ndarray, big_endian: bool) -> dict[str, np.ndarray]:
        """Columns [the field's own unit] of the records ``body`` (uint8, one row per record, the
        header cut off), as float64."""
        order = ">" if big_endian else "<"
        dt = np.dtype({"names": self.names, "formats": [order + PRIMITIVES[t] for t in self.types],
                       "offsets": self.offsets, "itemsize": body.shape[1]})
        rec = np.ascontiguousarray(body).view(dt).ravel()
        return {n: rec[n].astype(np.float64) for n in self.names}


MAX_DEPTH = 8  # nested message levels followed (a definition may be hostile: cycles, depth)


def _sections(text: str) -> tuple[str, dict[str, str]]:
    """The top-level definition and the dependencies (``MSG: type`` sections) of a ``.msg`` text."""
    parts = re.split(r"\n=+\n", "\n" + text.replace("\r\n", "\n"))
    deps = {}
    for part in parts[1:]:
        first, _, body = part.strip("\n").partition("\n")
        if first.startswith("MSG:"):
            deps[first[4:].strip()] = body
    return parts[0], deps


def _lookup(typ: str, package: str, deps: dict[str, str]) -> str | None:
    pkg, _, name = typ.rpartition("/")
    pkg = pkg.replace("/msg", "") or package
    for key in (f"{pkg}/{name}", f"{pkg}/msg/{name}", name):
        if key in deps:
            return deps[key]
    return None


def parse(text: str, package: str = "") -> tuple[dict[str, str], FlatLayout | None]:
    """Units of the fields of a ``.msg`` definition (``# [unit]`` comments; nested fields as
    ``part.field``) and, when every field is a fixed-size primitive or a nested message of them,
    its :class:`FlatLayout` (None otherwise: the general decoder)."""
    main, deps = _sections(text)
    names, types, units = [], [], {}
    flat = _walk(main, deps, package, "", names, types, units, 0)
    return units, (FlatLayout(names, types, units) if flat and names else None)


def _walk(body: str, deps, package: str, prefix: str, names, types, units, depth: int) -> bool:
    flat = True
    for raw in body.splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        m = _LINE.match(line)
        if m is None:
            flat = False  # an array, a constant (NAME=value), a bounded string, a default value ...
            continue
        typ, name, comment = m.groups()
        if comment:
            u = _UNIT.search("#" + comment)
            if u and u.group(1).strip():
                units[prefix + name] = u.group(1).strip()
        if typ in PRIMITIVES:
            names.append(prefix + name)
            types.append(typ)
            continue
        sub = _lookup(typ, package, deps) if "/" in typ or typ[:1].isupper() else None
        if sub is None or depth >= MAX_DEPTH:
            flat = False  # string, time, an undefined type
            continue
        flat = _walk(sub, deps, typ.rpartition("/")[0].replace("/msg", "") or package, prefix + name + ".",
                     names, types, units, depth + 1) and flat
    return flat
