"""Writing identified sections as a vehicle directory.

``-o DIR`` is always a new directory (an existing one is refused unless
``force``; it is never the input vehicle).  Without a base vehicle it is a
*partial* directory holding only the identified sections; with ``base`` it is a
copy of the base with those sections replaced (the other sections' text,
comments included, is kept).  Every identified number is listed with unit,
95 % interval and source runs in a ``[provenance.<section>]`` table.  The
directory is assembled beside the target and renamed into place, so a failed
job leaves nothing behind.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
from pathlib import Path

from hevval.core.errors import HevvalInputError
from hevval.identify.params import Identified


def toml_value(v) -> str:
    """A TOML literal for a str, bool, number, list or dict (inline table)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int,)) and not isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(float(f"{v:.8g}"))
    if isinstance(v, str):
        # JSON escapes every control character below U+0020, all valid escapes in a TOML basic
        # string; TOML also forbids a raw DEL
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    if hasattr(v, "item"):  # numpy scalar
        return toml_value(v.item())
    raise TypeError(f"no TOML form for {type(v).__name__}")


def section_text(name: str, keys: dict) -> str:
    return f"[{name}]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in keys.items())


def provenance_text(ident: Identified) -> str:
    """The ``[provenance.<kind>]`` table: runs, notes, one inline table per parameter."""
    lines = [f"[provenance.{ident.kind}]", f"runs = {toml_value(list(ident.runs))}",
             f"notes = {toml_value(list(ident.notes))}", "parameters = ["]
    for e in ident.estimates:
        lines.append("  " + toml_value(e.as_dict()) + ",")
    lines.append("]")
    return "\n".join(lines) + "\n"


_HEADER = re.compile(r"^\s*\[{1,2}\s*([A-Za-z0-9_.\"-]+)\s*\]{1,2}", re.M)


def drop_sections(text: str, names: set[str]) -> str:
    """``text`` without the TOML tables named in ``names`` (and their sub-tables)."""
    out, keep = [], True
    for line in text.splitlines(keepends=True):
        m = _HEADER.match(line)
        if m:
            head = m.group(1).strip('"')
            keep = not any(head == n or head.startswith(n + ".") for n in names)
        if keep:
            out.append(line)
    return "".join(out)


def check_output(out: Path, force: bool, inputs: list[Path]) -> None:
    """Refuse an existing ``out`` (unless ``force``) and any ``out`` that is an input directory."""
    out = Path(out)
    for p in inputs:
        if p is not None and out.resolve() == Path(p).resolve():
            raise HevvalInputError(out, "-o must be a new directory, not the input vehicle")
    if out.exists() and not force:
        raise HevvalInputError(out, "output exists (use --force to replace it)")
    if out.exists() and not out.is_dir():
        raise HevvalInputError(out, "output exists and is not a directory")


def write_vehicle_dir(out: Path, sections: dict[str, dict], files: dict[str, str], provenance: list[Identified],
                      base: Path | None = None, force: bool = False, name: str | None = None,
                      verify=None) -> Path:
    """Write a vehicle directory: ``sections`` (TOML table name -> keys) and ``files``
    (file name -> text, e.g. CSV tables) replace those of ``base`` (or form a partial
    directory).  Atomic: built in a temporary directory, then renamed onto ``out``.
    ``verify`` (e.g. :func:`hevval.models.params.load_vehicle`) is called on the
    temporary directory first: a vehicle it refuses is never put in place."""
    out = Path(out)
    check_output(out, force, [base] if base else [])
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        if base is not None:
            base = Path(base)
            if not (base / "vehicle.toml").is_file():
                raise HevvalInputError(base, "--base: not a vehicle directory (no vehicle.toml)")
            shutil.copytree(base, tmp, dirs_exist_ok=True)
            text = (tmp / "vehicle.toml").read_text(encoding="utf-8")
            text = drop_sections(text, set(sections) | {"provenance." + p.kind for p in provenance})
        else:
            text = f"name = {toml_value(name or 'identified')}\n"
        text = text.rstrip("\n") + "\n\n" + "\n".join(section_text(k, v) for k, v in sections.items())
        text += "\n" + "\n".join(provenance_text(p) for p in provenance)
        for fname, body in files.items():
            (tmp / fname).write_text(body, encoding="utf-8")
        (tmp / "vehicle.toml").write_text(text, encoding="utf-8")
        if verify is not None:
            try:
                verify(tmp)
            except HevvalInputError as e:  # named as the user knows it, not by the temporary folder
                raise HevvalInputError(out, "the identified vehicle would not load, nothing written: "
                                            + e.what.replace(str(tmp), str(out))) from None
        os.chmod(tmp, 0o755)
        if out.exists():
            old = out.with_name(f".{out.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(out, old)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out
