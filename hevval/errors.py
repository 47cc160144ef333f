"""The one error type for bad input.

Anything a user hands to hevval (a log, a mapping, a vehicle directory, a gate
file, a drive cycle) that cannot be used raises :class:`HevvalInputError`.
The CLI turns it into one line ``<path>: <what>`` and exit code 2; library
callers can catch it like any exception.
"""

from __future__ import annotations

import os


class HevvalInputError(Exception):
    """Bad user input: ``path`` names the file, ``what`` says what is wrong."""

    def __init__(self, path: str | os.PathLike | None, what: str):
        self.path = None if path is None else os.fspath(path)
        self.what = what
        super().__init__(str(self))

    def __str__(self) -> str:
        return f"{self.path}: {self.what}" if self.path else self.what


def read_toml(path: str | os.PathLike, what: str) -> dict:
    """Parse the TOML file ``path`` (a ``what``: "mapping", "gate file", ...);
    a missing or malformed file is a :class:`HevvalInputError` naming it."""
    import tomllib

    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise HevvalInputError(path, f"{what} not found") from None
    except IsADirectoryError:
        raise HevvalInputError(path, f"{what} is a directory, not a file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise HevvalInputError(path, f"not a valid TOML {what}: {e}") from None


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
