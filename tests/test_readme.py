"""Every line of the README's "Using it" block runs as written, in order, in a temporary folder
with the sample of ``hevval example`` (the block's first line makes it and goes there): each ends
in a verdict (exit 0 or 1), none in bad input (2) or a bug (3), and each file a line names as an
output is there afterwards."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

pytestmark = pytest.mark.slow


def using_it_lines() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Using it", 1)[1]
    block = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    return [ln for ln in block.splitlines() if ln.strip()]


def _command(line: str) -> str:
    """The line without its trailing comment (a # after two spaces, outside quotes)."""
    out, quote = [], None
    for i, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and line[max(0, i - 2):i] == "  ":
            break
        out.append(ch)
    return "".join(out).rstrip()


def test_the_block_starts_with_the_example_and_covers_the_commands():
    lines = using_it_lines()
    assert _command(lines[0]) == "hevval example demo && cd demo"
    used = {shlex.split(_command(ln))[1] for ln in lines if ln.startswith("hevval ")}
    from hevval.cli import app

    commands = {c.name for c in app.registered_commands} | {g.name for g in app.registered_groups}
    # every command a user has is shown once at least (the root options too)
    assert commands - used - {None} == set(), commands - used


def test_every_line_runs_as_written(tmp_path):
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}:{env.get('PATH', '')}"  # this installation's hevval
    cwd = tmp_path
    for line in using_it_lines():
        cmd = _command(line)
        res = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], cwd=cwd, env=env, capture_output=True, text=True,
                             timeout=900)
        assert res.returncode in (0, 1), (line, res.returncode, res.stdout[-1500:], res.stderr[-1500:])
        if cmd.startswith("hevval example demo && cd demo"):
            cwd = cwd / "demo"
        for flag, path in re.findall(r"(-o|--json|--traces|--html|--rrd|--junit|--foxglove-layout) (\S+)", cmd):
            if path != "-":
                assert (cwd / path).exists(), (line, path)
    assert (cwd / "results").is_dir() and (cwd / "my_pack" / "vehicle.toml").is_file()


@pytest.mark.parametrize("words,cword,expect", [("hevval ex", 1, "example"), ("hevval validate --jun", 2, "--junit"),
                                                ("hevval campaign va", 2, "validate")])
def test_shell_completion_completes_commands_and_options(words, cword, expect):
    # what bash's completion function asks (the script `hevval --show-completion` prints)
    env = dict(os.environ, COMP_WORDS=words, COMP_CWORD=str(cword), _HEVVAL_COMPLETE="complete_bash")
    res = subprocess.run([sys.executable, "-m", "hevval"], env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and expect in res.stdout.split(), (res.stdout, res.stderr)


def test_show_completion_prints_the_bash_script():
    env = dict(os.environ, SHELL="/bin/bash")
    res = subprocess.run([sys.executable, "-m", "hevval", "--show-completion"], env=env, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0 and "_hevval_completion" in res.stdout and "complete " in res.stdout
