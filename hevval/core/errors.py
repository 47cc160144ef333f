"""The one error type for bad input.

Anything a user hands to hevval (a log, a mapping, a vehicle directory, a gate
file, a drive cycle) that cannot be used raises :class:`HevvalInputError`.
The CLI turns it into one line ``<path>: <what>`` and exit code 2; library
callers can catch it like any exception.
"""

from __future__ import annotations

import os
import re

#: longest error line (a 100 MB CSV cell must not become a 100 MB message)
MAX_MESSAGE = 1000
_UNPRINTABLE = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029\u200e\u200f\u202a-\u202e\u2066-\u2069\ud800-\udfff]")


def escape(text: str) -> str:
    """``text`` safe for a terminal, HTML-free contexts and XML: control characters
    (ANSI escape sequences, carriage returns, bidi overrides) become ``\\xNN`` /
    ``\\uNNNN`` escapes; everything printable is kept."""
    return _UNPRINTABLE.sub(_escaped, text)


def _escaped(m) -> str:
    c = ord(m.group())
    return f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}"


def excerpt(text, limit: int = 60) -> str:
    """A short escaped excerpt of ``text`` (from a file hevval could not parse), never more
    than about ``limit`` characters."""
    text = text if isinstance(text, str) else repr(text)
    if len(text) > limit:
        text = text[:limit] + f"... ({len(text)} characters)"
    return escape(text)


class HevvalInputError(Exception):
    """Bad user input: ``path`` names the file, ``what`` says what is wrong."""

    def __init__(self, path: str | os.PathLike | None, what: str):
        self.path = None if path is None else os.fspath(path)
        self.what = what
        super().__init__(str(self))

    def __str__(self) -> str:
        # names from inside a log (topics, fields) and odd file names end up here:
        # escaped, and capped, before they reach a terminal or a report
        text = escape(f"{self.path}: {self.what}" if self.path else self.what)
        return text if len(text) <= MAX_MESSAGE else text[:MAX_MESSAGE] + " ..."


def read_toml(path: str | os.PathLike, what: str) -> dict:
    """Parse the TOML file ``path`` (a ``what``: "mapping", "gate file", ...);
    a missing or malformed file is a :class:`HevvalInputError` naming it."""
    import tomllib

    from hevval.core.limits import MAX_TOML_DEPTH
    from hevval.core.schema import data_file, depth

    data_file(path, what)  # a regular file of bounded size: not /dev/zero, not a directory
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise HevvalInputError(path, f"not a valid TOML {what}: {excerpt(str(e), 200)}") from None
    except RecursionError:
        doc = None
    limit = int(MAX_TOML_DEPTH.value)
    if doc is None or depth(doc, limit) < 0:
        raise HevvalInputError(path, f"{what} nests tables or arrays more than {limit} deep "
                                     f"(raise {MAX_TOML_DEPTH.env} if that is intended)")
    return doc


def require_extra(module: str, extra: str, what: str, path: str | os.PathLike | None = None) -> None:
    """Bad input (exit 2), not a crash, when an optional dependency is not installed:
    ``what`` needs ``module``, which ``pip install hevval[extra]`` brings."""
    import importlib.util

    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        raise HevvalInputError(path, f"{what} needs the optional package '{module}': install hevval[{extra}]")
