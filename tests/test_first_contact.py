"""First contact (issue 10 item 9, issue 9 item 12): version, help texts, a closed pipe,
gzip logs in inspect, and a README whose examples run."""

from __future__ import annotations

import gzip
import inspect
import os
import re
import shlex
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from conftest import ROOT

from hevval.cli import app

BENCH = ROOT / "datasets" / "bench"
README = (ROOT / "README.md").read_text()


def _commands(typer_app, prefix=()):
    for info in typer_app.registered_commands:
        yield (*prefix, info.name), info.callback
    for group in typer_app.registered_groups:
        yield from _commands(group.typer_instance, (*prefix, group.name))


def _help_texts(callback):
    """The help strings a command declares: its docstring and each parameter's help=."""
    texts = [inspect.getdoc(callback) or ""]
    for prm in inspect.signature(callback).parameters.values():
        texts.append(getattr(prm.default, "help", None) or "")
    return texts


@pytest.mark.parametrize("command", [c for c, _ in _commands(app)] + [()], ids=lambda c: " ".join(c) or "hevval")
def test_help_is_plain_and_keeps_bracketed_text(command):
    res = CliRunner().invoke(app, [*command, "--help"], env={"COLUMNS": "250", "TERMINAL_WIDTH": "250"})
    assert res.exit_code == 0, res.output
    assert not re.search(r"<(bool|path|text|float|int|list\[[^>]*)>", res.output), res.output
    callback = dict(_commands(app)).get(command)
    if callback is None:
        return
    for text in _help_texts(callback):
        for token in re.findall(r"\[[^\[\]\s]+\]", text.replace("\\[", "[")):
            assert token in res.output, (token, res.output)


def test_toml_sections_in_help_survive_rich():
    out = CliRunner().invoke(app, ["inspect", "--help"], env={"COLUMNS": "250"}).output
    assert "[can]" in out and "[time]" in out


def _validate_into_a_closed_pipe(*args):
    """stdout is a pipe whose reader has gone before anything is printed (``| head -0``)."""
    r, w = os.pipe()
    os.close(r)
    try:
        res = subprocess.run([sys.executable, "-m", "hevval", "validate", *map(str, args)], stdout=w,
                             stderr=subprocess.PIPE, text=True, timeout=300)
    finally:
        os.close(w)
    return res


def test_a_closed_pipe_ends_quietly_with_the_verdicts_exit_code(tmp_path):
    res = _validate_into_a_closed_pipe(BENCH / "ece15_bench.mcap")
    assert res.returncode == 0 and res.stderr == ""
    strict = tmp_path / "strict.toml"
    strict.write_text("[battery_voltage]\nr2 = { min = 0.999999 }\n")
    res = _validate_into_a_closed_pipe(BENCH / "ece15_bench.mcap", "--gates", strict)
    assert res.returncode == 1 and res.stderr == ""


def test_head_1_gets_the_first_line_and_the_exit_code_stays(tmp_path):
    res = subprocess.run(f"{shlex.quote(sys.executable)} -m hevval validate {BENCH / 'ece15_bench.mcap'} | head -1; "
                         "exit ${PIPESTATUS[0]}", shell=True, executable="/bin/bash", capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout.startswith("hevval validate:") and res.stderr == ""


def test_inspect_of_a_gzipped_log_is_the_table_of_the_plain_log(cli, tmp_path):
    plain = tmp_path / "ctcbc_bench.log"
    plain.write_bytes(gzip.decompress((BENCH / "ctcbc_bench.log.gz").read_bytes()))
    dbc = BENCH / "ctcbc_bench.dbc"
    code_gz, out_gz, _ = cli("inspect", BENCH / "ctcbc_bench.log.gz", "--dbc", dbc)
    code, out, _ = cli("inspect", plain, "--dbc", dbc)
    assert code_gz == code == 0
    assert out_gz.split("\n", 1)[0].startswith(str(BENCH / "ctcbc_bench.log.gz"))
    assert out_gz.split("\n", 1)[1] == out.split("\n", 1)[1] and "EEC1" in out


def test_readme_documents_what_a_new_user_needs():
    for word in ("hevval drivability", "--html", "--rrd", "--junit", " -v ", "--json -", "**3**", "--debug",
                 "HEVVAL_DEBUG", "hevval --version", "hevval[rerun]", "hevval[mdf]"):
        assert word in README, word
    from hevval.cli._common import FIRST_BUILD

    # the simulator's first-build time is quoted once, as measured, and the message agrees
    assert README.count("17 s of") == 1 and FIRST_BUILD in README.replace("\n", " ")


def test_readme_ingest_example_produces_a_run_that_validates(tmp_path):
    # the README's examples run in the folder `hevval example` writes (all of them: tests/test_readme.py)
    lines = [ln.split("  #")[0].strip() for ln in README.splitlines() if ln.startswith("hevval ingest ")]
    assert len(lines) == 1, lines
    ingest = shlex.split(lines[0])
    out = ingest[ingest.index("-o") + 1]
    assert f"hevval validate {out}" in README
    from hevval.scaffold.example import FILES

    for name in FILES:
        (tmp_path / name).symlink_to(BENCH / name)
    for cmd in (ingest, ["hevval", "validate", out, "-q"]):
        res = subprocess.run([sys.executable, "-m", *cmd], cwd=tmp_path, capture_output=True, text=True)
        assert res.returncode == 0, (cmd, res.stderr)
