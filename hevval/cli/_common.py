"""What every command shares, applied to each one by construction (:func:`tidy_app`).

Exit codes mean one thing each:

* 0 passed, 1 a gate failed (the command says so with ``typer.Exit``);
* 2 bad input or usage: :class:`~hevval.core.errors.HevvalInputError` becomes one line
  ``error: <path>: <what>``; click's own usage errors exit 2 as well;
* 3 internal error: any other exception becomes the one line
  ``hevval hit a bug: <type>: <message> - please report; --debug shows the traceback``
  (``--debug`` anywhere on the command line, or ``HEVVAL_DEBUG=1``, adds the traceback);
* 130 interrupted (Ctrl-C).

Outputs are options declared with :func:`output_option`; before the command body runs
they are checked against every input and each other (:func:`hevval.core.atomic.check_outputs`),
and every file is written through :mod:`hevval.core.atomic`.  A reader that closes standard
output early (``hevval validate RUN | head -1``) ends the printing, not the command: the
verdict's exit code is kept.
"""

from __future__ import annotations

import functools
import inspect
import os
import re
import sys

import typer

EXIT_OK, EXIT_GATE_FAILED, EXIT_BAD_INPUT, EXIT_BUG, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
#: the simulator's first build, as measured (README quotes the same figure)
FIRST_BUILD = "about 17 s of CPU time"

_debug = False


def set_debug(on: bool = True) -> None:
    global _debug
    _debug = on


def debugging() -> bool:
    return _debug or os.environ.get("HEVVAL_DEBUG", "") not in ("", "0")


def output_option(*flags: str, help: str, default=None, annotated: bool = False):
    """A ``typer.Option`` naming a file the command writes (``-`` = standard output).

    Declaring an output this way is what makes :func:`guarded` check it against the
    inputs and the other outputs before the command runs; every other path-like value
    the command is given counts as an input.  Use it as the default
    (``out: Path = output_option("-o", help=...)``) or, with ``annotated=True``, inside
    ``Annotated`` (the default then in the signature)."""
    info = typer.Option(*flags, help=help) if annotated else typer.Option(default, *flags, help=help)
    info.hevval_output = True
    return info


def _one_line(text: str, limit: int = 400) -> str:
    text = " ".join(str(text).split())
    text = "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def bug_line(exc: BaseException) -> str:
    return (f"hevval hit a bug: {type(exc).__name__}: {_one_line(exc) or '(no message)'} - please report; "
            f"--debug shows the traceback")


def report_bug(exc: BaseException) -> None:
    """The exit-3 line on stderr (the traceback first with ``--debug``)."""
    if debugging():
        import traceback

        traceback.print_exception(exc, file=sys.stderr)
    print(bug_line(exc), file=sys.stderr)


def _control_flow() -> tuple[type[BaseException], ...]:
    """Exceptions that carry an exit code or a usage error to click: typer bundles its
    own click in some versions, so both typer's and (when loaded) click's are let through."""
    click_exception = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")
    classes = [SystemExit, typer.Exit, typer.Abort, click_exception]
    click = sys.modules.get("click")
    if click is not None:
        classes += [click.exceptions.Exit, click.exceptions.Abort, click.exceptions.ClickException]
    return tuple(classes)


def _infos(fn):
    """(name, typer parameter info, annotation) of a command's parameters, declared either as
    ``x: T = typer.Option(...)`` or as ``x: Annotated[T, typer.Option(...)]``."""
    import typing

    try:
        hints = typing.get_type_hints(fn, include_extras=True)
    except Exception:  # noqa: BLE001 - unresolvable annotations: no metavars, no roles from them
        hints = {}
    for name, prm in inspect.signature(fn).parameters.items():
        hint = hints.get(name, str)
        info = prm.default
        if typing.get_origin(hint) is typing.Annotated:
            hint, *meta = typing.get_args(hint)
            info = next((m for m in meta if hasattr(m, "param_decls")), info)
        if hasattr(info, "param_decls"):
            yield name, info, hint


def _roles(fn) -> dict[str, str]:
    """Parameter name -> option flag, for the parameters declared with :func:`output_option`."""
    outs = {}
    for name, info, _ in _infos(fn):
        if getattr(info, "hevval_output", False):
            decls = [d for d in (info.param_decls or ()) if d.startswith("--")] or list(info.param_decls or [name])
            outs[name] = decls[0]
    return outs


def _paths(value) -> list:
    if isinstance(value, (list, tuple)):
        return [v for v in value if isinstance(v, (str, os.PathLike))]
    return [value] if isinstance(value, (str, os.PathLike)) else []


class _PipeSafe:
    """Standard output that stops printing, silently, once its reader has gone."""

    def __init__(self, stream) -> None:
        self._stream, self.closed_by_reader = stream, False

    def write(self, s):
        if not self.closed_by_reader:
            try:
                return self._stream.write(s)
            except BrokenPipeError:
                self.closed_by_reader = True
        return len(s)

    def flush(self):
        if not self.closed_by_reader:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self.closed_by_reader = True

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _silence_stdout_fd(stream) -> None:
    # the interpreter flushes stdout at exit: point the descriptor at /dev/null so that
    # flush neither fails nor prints "Exception ignored ... BrokenPipeError"
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, stream.fileno())
        os.close(fd)
    except (OSError, ValueError, AttributeError):
        pass


def guarded(fn):
    """Wrap a command: outputs checked up front, exit codes 2/3/130 as in this module's doc,
    ``-`` as an output moves the command's own printing to stderr."""
    if getattr(fn, "_hevval_guarded", False):
        return fn
    outputs = _roles(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from hevval.core import atomic
        from hevval.core.errors import HevvalInputError

        real_stdout = sys.stdout
        safe = _PipeSafe(real_stdout)
        try:
            with atomic.session() as s:
                outs = {outputs[k]: _paths(v) for k, v in kwargs.items() if k in outputs and v is not None}
                ins = [p for k, v in kwargs.items() if k not in outputs for p in _paths(v)]
                atomic.check_outputs(outs, ins)
                s.stdout = safe
                # with ``-`` among the outputs, stdout carries that file only
                sys.stdout = sys.stderr if any(p == "-" for ps in outs.values() for p in map(os.fspath, ps)) else safe
                try:
                    return fn(*args, **kwargs)
                finally:
                    sys.stdout = real_stdout
                    if safe.closed_by_reader:
                        _silence_stdout_fd(real_stdout)
        except HevvalInputError as e:
            print("error: " + _one_line(e, 1000), file=sys.stderr)
            raise typer.Exit(EXIT_BAD_INPUT) from None
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            raise typer.Exit(EXIT_INTERRUPTED) from None
        except _control_flow():
            raise
        except Exception as e:  # noqa: BLE001 - this is the one place a bug becomes exit 3
            report_bug(e)
            raise typer.Exit(EXIT_BUG) from None

    wrapper._hevval_guarded = True
    return wrapper


# rich reads "[can]" or "[time]" in a help text as a style tag and drops it
_RICH_TAG = re.compile(r"(?<!\\)(\[[a-z#/@][^\[\]]*\])")


def _escape_markup(text: str | None) -> str | None:
    return None if text is None else _RICH_TAG.sub(r"\\\1", text)


def _metavar(annotation, is_argument: bool, name: str) -> str:
    """Plain metavars instead of typer's ``<bool>``, ``<list[Path]>``..."""
    import typing

    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    origin = typing.get_origin(annotation)
    if origin is typing.Union and args:
        return _metavar(args[0], is_argument, name)
    if origin in (list, tuple):
        return _metavar(args[0] if args else str, is_argument, name) + " ..."
    if is_argument:
        return name.upper()
    if annotation is bool:
        return ""
    return {int: "INT", float: "NUMBER"}.get(annotation, "PATH" if "Path" in str(annotation) else "TEXT")


def _tidy_callback(fn):
    """Metavars and escaped help texts on a command's parameters (in place on their infos)."""
    for name, info, hint in _infos(fn):
        info.help = _escape_markup(info.help)
        if info.metavar is None:
            is_argument = type(info).__name__ == "ArgumentInfo"
            info.metavar = _metavar(hint, is_argument, name)
            if getattr(info, "hevval_output", False) and info.metavar == "PATH":
                info.metavar = "FILE"


def _plain_params(command, ctx):
    """No ``<bool>`` after ``--help`` and no ``<path>`` or braces around an argument."""
    for param in command.params:
        if getattr(param, "is_flag", False) and getattr(param, "metavar", "") is None:
            param.metavar = ""  # typer's own --install-completion / --show-completion: no <bool>
        if type(param).__name__ == "TyperArgument":
            param.display_type_rich = lambda ctx: None
            if hasattr(param, "_usage_display_name"):
                param._usage_display_name = lambda p=param: p.display_name_raw + ("..." if p.nargs != 1 else "")
    helper = command.get_help_option(ctx)
    if helper is not None and helper.metavar is None:
        helper.metavar = ""


def _command_class(base):
    class Command(base):
        def get_help_option(self, ctx):
            opt = super().get_help_option(ctx)
            if opt is not None and getattr(opt, "metavar", "") is None:
                opt.metavar = ""
            return opt

        def format_help(self, ctx, formatter):
            _plain_params(self, ctx)
            return super().format_help(ctx, formatter)

        def get_usage(self, ctx):
            _plain_params(self, ctx)
            return super().get_usage(ctx)

    Command._hevval_tidy = True
    Command.__name__ = Command.__qualname__ = f"Hevval{base.__name__}"
    return Command


def tidy_app(app: typer.Typer) -> None:
    """Give every command of ``app`` (and of its sub-apps) :func:`guarded`, plain metavars
    and help texts whose brackets survive rich; a new command gets all of it by being
    registered."""
    for info in app.registered_commands:
        if info.callback is None:
            continue
        _tidy_callback(info.callback)
        info.help = _escape_markup(info.help if info.help is not None else inspect.getdoc(info.callback))
        info.callback = guarded(info.callback)
        if not getattr(info.cls, "_hevval_tidy", False):
            from typer.core import TyperCommand

            info.cls = _command_class(info.cls or TyperCommand)
    for group in app.registered_groups:
        if group.typer_instance is not None:
            tidy_app(group.typer_instance)


def announce_simulator_build() -> None:
    """One line on stderr when this run will first compile the simulator for the machine."""
    from hevval.sim import aot

    if aot.pending():
        print(f"compiling the simulator for this machine once ({FIRST_BUILD}; kept in {aot.build_dir().parent})",
              file=sys.stderr)
