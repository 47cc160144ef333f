"""The ``hevval`` command line.

Each subcommand lives in its own module of this package and exposes
``register(app)``; the module is a few lines of typer over one library call.
Modules are discovered, so adding a command is adding a file; every registered
command then gets the shared exit codes, output checks and help layout of
:mod:`hevval.cli._common` (:func:`~hevval.cli._common.tidy_app`).  Heavy libraries
are imported inside the command functions so that ``hevval --help`` is instant.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys

import typer

from typer.core import TyperGroup

from hevval.cli._common import EXIT_BUG, EXIT_INTERRUPTED, _command_class, report_bug, set_debug, tidy_app

app = typer.Typer(
    name="hevval",
    help="Validate hybrid-electric powertrain models against bench measurements.\n\n"
         "Exit codes: 0 passed, 1 a gate failed, 2 bad input or usage, 3 internal error (a bug).",
    no_args_is_help=True,
    add_completion=True,  # --install-completion / --show-completion for bash, zsh, fish, PowerShell
    pretty_exceptions_enable=False,
    cls=_command_class(TyperGroup),
)


def _broken_module(name: str, exc: BaseException):
    def command() -> None:
        raise RuntimeError(f"command module hevval.cli.{name} failed to load: {type(exc).__name__}: {exc}")

    command.__doc__ = f"(unavailable: hevval.cli.{name} failed to load)"
    return command


def _register_commands() -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        try:
            module = importlib.import_module(f"{__name__}.{info.name}")
        except Exception as e:  # noqa: BLE001 - one broken module must not take every command down
            app.command(info.name.replace("_", "-"))(_broken_module(info.name, e))
            continue
        register = getattr(module, "register", None)
        if register is not None:
            register(app)
    tidy_app(app)


def _print_version(value: bool) -> None:
    if value:
        from hevval import __version__
        typer.echo(f"hevval {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", is_eager=True, callback=_print_version, metavar="",
                                 help="Print the version and exit."),
    debug: bool = typer.Option(False, "--debug", metavar="",
                               help="Show the traceback of an internal error (also HEVVAL_DEBUG=1)."),
    max_samples: float = typer.Option(None, "--max-samples", show_default=False, metavar="N",
                                      help="Cap on the samples of the resampled time grid (default 1e8; "
                                           "also HEVVAL_MAX_SAMPLES; docs/limits.md lists every limit)."),
) -> None:
    set_debug(debug)  # per invocation: an in-process caller's next command starts without it
    if max_samples is not None:
        import os

        os.environ["HEVVAL_MAX_SAMPLES"] = repr(max_samples)  # read where the grid is sized


_register_commands()


def main(argv: list[str] | None = None) -> None:
    """The console entry point: ``--debug`` is accepted anywhere on the line; anything
    that escapes a command (typer itself, the root callback) is exit 3 too."""
    args = list(sys.argv[1:] if argv is None else argv)
    end = args.index("--") if "--" in args else len(args)
    if "--debug" in args[:end]:  # after the command too: moved to where the root option reads it
        args = ["--debug"] + [a for a in args[:end] if a != "--debug"] + args[end:]
    try:
        app(args=args, prog_name="hevval")
    except SystemExit:
        raise
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(EXIT_INTERRUPTED)
    except Exception as e:  # noqa: BLE001 - an error outside every command is still one line
        report_bug(e)
        sys.exit(EXIT_BUG)
