"""The ``hevval`` command line.

Each subcommand lives in its own module of this package and exposes
``register(app)``; the module is a few lines of typer over one library call.
Modules are discovered, so adding a command is adding a file.  Heavy libraries
are imported inside the command functions so that ``hevval --help`` is instant.
"""

from __future__ import annotations

import importlib
import pkgutil

import typer

app = typer.Typer(
    name="hevval",
    help="Validate hybrid-electric powertrain models against bench measurements.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _register_commands() -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(app)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", help="Print the version and exit."),
          max_samples: float = typer.Option(None, "--max-samples", show_default=False,
                                            help="Cap on the samples of the resampled time grid (default 1e8; "
                                                 "also HEVVAL_MAX_SAMPLES; docs/limits.md lists every limit).")
          ) -> None:
    if max_samples is not None:
        import os

        os.environ["HEVVAL_MAX_SAMPLES"] = repr(max_samples)  # read where the grid is sized
    if version:
        from hevval import __version__

        typer.echo(__version__)
        raise typer.Exit(0)


_register_commands()


def main() -> None:
    app()
