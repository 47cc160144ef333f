"""What every command shares: turning bad input into one line and exit code 2."""

from __future__ import annotations

import functools
import sys

import typer

EXIT_OK, EXIT_GATE_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def guarded(fn):
    """Run a command body; :class:`HevvalInputError` becomes ``error: <path>: <what>`` on
    stderr and exit code 2, with no traceback."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from hevval.errors import HevvalInputError

        try:
            return fn(*args, **kwargs)
        except HevvalInputError as e:
            print("error: " + " ".join(str(e).split()), file=sys.stderr)
            raise typer.Exit(EXIT_BAD_INPUT) from None

    return wrapper


def announce_simulator_build() -> None:
    """One line on stderr when this run will first compile the simulator for the machine."""
    from hevval.sim import aot

    if aot.pending():
        print(f"compiling the simulator for this machine once (about 15 s; kept in {aot.build_dir().parent})",
              file=sys.stderr)
