"""Every output hevval writes goes through here: checked, then written atomically.

Three promises, kept by one mechanism for every command:

* **never overwrite an input** -- :func:`check_outputs` compares each output with each
  input before any work (same file by inode, so hard links, symlinks and ``..`` are
  seen through; a file inside an input directory counts as that input), and
  :func:`atomic_path` refuses, at write time, a target that this command has opened for
  reading on its own (a DBC named in a mapping, the default gate file...), recorded by an
  audit hook on ``open``;
* **never lose an output** -- two outputs naming the same file are refused up front;
  a regular file is written to a temporary file beside it and renamed onto it only when
  complete (an interrupted job leaves the old file, or nothing);
* **never replace what is not a regular file** -- a device, FIFO or socket (``/dev/null``,
  ``/dev/full``, ``/dev/stdout``, a named pipe) is written in place; ``-`` means standard
  output.  A symlinked output replaces the file the link points to and keeps the link.

No folder is ever created: a missing parent folder is bad input (exit 2), as is an
existing directory named as an output.  Failures to write (disk full, permission) are
:class:`~hevval.core.errors.HevvalInputError` naming the output.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import sys
import tempfile
from pathlib import Path

from hevval.core.errors import HevvalInputError

STDOUT = "-"
# errors of the place written to, not of hevval: the user can fix them (exit 2)
_WRITE_ERRNOS = {errno.ENOSPC, errno.EACCES, errno.EPERM, errno.EROFS, errno.EDQUOT, errno.EFBIG,
                 errno.EISDIR, errno.ENOTDIR, errno.EIO}


class _Session:
    """What one command has read: inputs named on the command line and files it opened."""

    def __init__(self, stdout) -> None:
        self.opened: set[str] = set()
        self.stdout = stdout  # where ``-`` goes (the command's own prints may be moved to stderr)


_session: _Session | None = None
_hook_installed = False


def _audit(event: str, args) -> None:
    # sys.addaudithook cannot be removed: the hook costs one comparison outside a command
    if event != "open" or _session is None:
        return
    path, mode, flags = args
    if not isinstance(path, (str, bytes)):
        return  # an open file descriptor
    if mode is not None:
        reading = not any(c in mode for c in "wax+")
    else:
        reading = (flags or 0) & os.O_ACCMODE == os.O_RDONLY
    if reading:
        _session.opened.add(os.fsdecode(path))


@contextlib.contextmanager
def session():
    """Record, for the duration of one command, every file it opens for reading, so that
    :func:`atomic_path` can refuse to replace one of them."""
    global _session, _hook_installed
    if not _hook_installed:
        sys.addaudithook(_audit)
        _hook_installed = True
    previous, _session = _session, _Session(sys.stdout)
    try:
        yield _session
    finally:
        _session = previous


def _identity(path: str | os.PathLike) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def _in_place(path: str) -> bool:
    """Targets written in place: anything that exists and is not a regular file, and the
    kernel's pseudo files (``/dev/stdout`` resolves to ``/proc/self/fd/1``)."""
    if os.path.abspath(path).startswith(("/dev/", "/proc/")):
        return True
    try:
        return not stat.S_ISREG(os.stat(path).st_mode)
    except FileNotFoundError:
        return False


def check_outputs(outputs: dict[str, list], inputs: list) -> None:
    """Refuse, before any work, an output that is an input, names the same file as another
    output, is an existing directory or lies in a folder that does not exist.

    ``outputs`` maps an option (``--json``) to the paths given for it; ``inputs`` lists
    every path the command was given to read (files or directories; values that name no
    existing path are ignored).  Raises :class:`HevvalInputError`.
    """
    ins = []
    for p in inputs:
        p = os.fspath(p)
        if p != STDOUT and os.path.exists(p):
            ins.append((p, _identity(p), os.path.realpath(p), os.path.isdir(p)))
    seen: dict[str, str] = {}
    for flag, paths in outputs.items():
        for p in paths:
            p = os.fspath(p)
            if p == STDOUT:
                key = STDOUT
            else:
                real = os.path.realpath(p)
                if os.path.isdir(p):
                    raise HevvalInputError(p, f"{flag}: is a directory; name a file to write")
                parent = os.path.dirname(real)
                if not os.path.isdir(parent):
                    raise HevvalInputError(p, f"{flag}: folder {parent} does not exist (hevval creates no folders)")
                ident = _identity(p)
                for src, src_ident, src_real, is_dir in ins:
                    same = ident is not None and ident == src_ident
                    inside = is_dir and real.startswith(src_real.rstrip("/") + "/")
                    if same or inside:
                        what = "is the input" if same else "is inside the input folder"
                        raise HevvalInputError(p, f"{flag}: {what} {src}; refusing to overwrite an input")
                if (_in_place(p) or _in_place(real)) and not os.path.isfile(real):
                    continue  # /dev/null twice is harmless: devices are not "lost"
                key = f"{ident}" if ident is not None else real
            if key in seen:
                raise HevvalInputError(p, f"{seen[key]} and {flag} name the same output; one would be lost")
            seen[key] = flag


def _refuse_if_read(path: str) -> None:
    if _session is None or not os.path.exists(path):
        return
    ident = _identity(path)
    for opened in _session.opened:
        if _identity(opened) == ident:
            raise HevvalInputError(path, f"was read by this command ({opened}); refusing to overwrite an input")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, replaces_input: bool = False):
    """Yield the path to write ``path``'s new content to.

    A regular file (or a new one) gets a temporary file beside it, renamed onto it on
    success and removed on failure; the existing file's permission bits are kept.  A
    device, FIFO or ``/dev/*`` path is yielded itself (written in place); ``-`` yields a
    temporary file copied to standard output on success.  ``replaces_input`` allows
    replacing a file this command read (a derived table regenerated on purpose).
    """
    p = os.fspath(path)
    try:
        if p == STDOUT:
            with tempfile.TemporaryDirectory(prefix="hevval-") as d:
                tmp = Path(d) / "stdout"
                yield tmp
                out = _session.stdout if _session is not None else sys.stdout
                out.flush()
                with open(tmp, "rb") as src:
                    shutil.copyfileobj(src, getattr(out, "buffer", out))
                out.flush()
            return
        real = os.path.realpath(p)  # a symlink: replace its target, keep the link
        if _in_place(p) or _in_place(real):
            yield Path(p)
            return
        if os.path.isdir(real):
            raise HevvalInputError(p, "is a directory; name a file to write")
        parent = os.path.dirname(real)
        if not os.path.isdir(parent):
            raise HevvalInputError(p, f"folder {parent} does not exist (hevval creates no folders)")
        if not replaces_input:
            _refuse_if_read(real)
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(real)}.", suffix=".tmp", dir=parent)
        os.close(fd)
        try:
            mode = stat.S_IMODE(os.stat(real).st_mode)
        except FileNotFoundError:
            umask = os.umask(0)  # mkstemp makes the file private (0600); a new output gets the usual mode
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        try:
            yield Path(tmp)
            os.replace(tmp, real)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            raise
    except OSError as e:
        if e.errno in _WRITE_ERRNOS or "No space left" in str(e):
            raise HevvalInputError(p, f"cannot write: {e.strerror or e}") from None
        raise


def write_bytes(path: str | os.PathLike, data: bytes, *, replaces_input: bool = False) -> None:
    with atomic_path(path, replaces_input=replaces_input) as tmp:
        with open(tmp, "wb") as f:  # not Path.write_bytes: same call for a device
            f.write(data)


def write_text(path: str | os.PathLike, text: str, *, replaces_input: bool = False) -> None:
    write_bytes(path, text.encode("utf-8"), replaces_input=replaces_input)
