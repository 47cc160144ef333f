"""Never overwrite an input, never lose an output, never replace what is not a regular
file (issue 10 item 3): one test per output row of the issue's table, and the rules behind
them (:mod:`hevval.core.atomic`, applied to every command by :func:`hevval.cli._common.guarded`)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path
from typing import Annotated, Optional  # noqa: F401 - annotations of the commands made in a test

import pytest

from conftest import ROOT

from hevval.cli._common import output_option

BENCH = ROOT / "datasets" / "bench"
RUN = BENCH / "ece15_bench.mcap"
as_root = pytest.mark.skipif(os.geteuid() != 0, reason="writing to /dev/full and /dev/null as root is the CI case")


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.fixture
def run(tmp_path):
    p = tmp_path / "run.mcap"
    shutil.copyfile(RUN, p)
    return p


def _one_error_line(err: str, *words: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for w in words:
        assert w in lines[0], (w, lines[0])


# --- the table ---------------------------------------------------------------

def test_json_onto_the_input_run_is_refused_and_the_input_kept(cli, run):
    before = _sha(run)
    code, _, err = cli("validate", run, "-q", "--json", run)
    assert code == 2 and _sha(run) == before
    _one_error_line(err, str(run), "--json", "input")


def test_traces_onto_the_input_csv_is_refused_and_the_input_kept(cli, tmp_path):
    csv = tmp_path / "run.csv"
    assert cli("ingest", RUN, "-o", csv)[0] == 0
    before = _sha(csv)
    code, _, err = cli("validate", csv, "-q", "--traces", csv)
    assert code == 2 and _sha(csv) == before
    _one_error_line(err, "--traces", "input")


def test_json_to_an_existing_directory_is_exit_2(cli, run, tmp_path):
    code, _, err = cli("validate", run, "-q", "--json", tmp_path)
    assert code == 2
    _one_error_line(err, "is a directory")


@as_root
@pytest.mark.parametrize("device, minor", [("null", 3), ("full", 7)])
def test_a_device_is_written_in_place_never_replaced(cli, run, tmp_path, device, minor):
    """``--json /dev/null`` and ``--json /dev/full`` as root (the CI case).  The test writes
    to its own nodes of the same devices (char 1,3 and 1,7): a regression must not replace
    the machine's /dev/null while the suite runs."""
    node = tmp_path / device
    os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(1, minor))
    before = os.stat(node)
    code, _, err = cli("validate", run, "-q", "--json", node)
    after = os.stat(node)
    assert stat.S_ISCHR(after.st_mode) and (after.st_ino, after.st_rdev) == (before.st_ino, before.st_rdev)
    if device == "null":
        assert code == 0, err
    else:  # the write itself fails: the user's disk is full, not hevval broken
        assert code == 2
        _one_error_line(err, str(node), "No space left on device")
    assert sorted(os.listdir(tmp_path)) == sorted([device, "run.mcap"])  # no temporary left beside it


def test_dev_paths_are_written_in_place():
    """The real /dev/null, /dev/full and /dev/stdout (a link to /proc/self/fd/1, which may be a
    regular file when stdout is redirected) are never renamed onto: checked on the decision,
    not by writing to them."""
    from hevval.core.atomic import _in_place

    for p in ("/dev/null", "/dev/full", "/dev/stdout", "/proc/self/fd/1"):
        assert _in_place(p)


def test_the_same_output_twice_is_refused_before_anything_is_written(cli, run, tmp_path):
    out = tmp_path / "x.out"
    code, _, err = cli("validate", run, "-q", "--json", out, "--junit", out)
    assert code == 2 and not out.exists()
    _one_error_line(err, "--json and --junit", "same output")
    # also through another spelling of the same file
    (tmp_path / "sub").mkdir()
    code, _, err = cli("validate", run, "-q", "--json", out, "--junit", tmp_path / "sub" / ".." / "x.out")
    assert code == 2 and not out.exists()


def test_a_missing_folder_is_exit_2_and_never_created(cli, run, tmp_path):
    target = tmp_path / "nonexistent_dir" / "out.json"
    code, _, err = cli("validate", run, "-q", "--json", target)
    assert code == 2 and not target.parent.exists()
    _one_error_line(err, "does not exist")
    code, _, err = cli("validate", run, "-q", "--json", "/nonexistent_dir/out.json")
    assert code == 2 and not os.path.exists("/nonexistent_dir")


# --- the rules behind the rows --------------------------------------------------------

def test_links_to_an_input_are_the_input(cli, run, tmp_path):
    hard, soft = tmp_path / "hard.json", tmp_path / "soft.json"
    os.link(run, hard)
    soft.symlink_to(run)
    before = _sha(run)
    for out in (hard, soft):
        code, _, err = cli("validate", run, "-q", "--json", out)
        assert code == 2 and _sha(run) == before, err


def test_an_output_inside_an_input_folder_is_refused(cli, run, tmp_path):
    vehicle = tmp_path / "veh"
    shutil.copytree(ROOT / "datasets" / "vehicles" / "reference_bus", vehicle)
    code, _, err = cli("validate", run, "-q", "--vehicle", vehicle, "--json", vehicle / "report.json")
    assert code == 2 and not (vehicle / "report.json").exists()
    _one_error_line(err, "inside the input folder")


def test_a_file_the_command_opened_on_its_own_is_not_overwritten(cli, tmp_path):
    """The mapping names the DBC; the command line does not.  The audit hook on ``open``
    records it and the writer refuses to replace it."""
    for name in ("ctcbc_bench.log.gz", "ctcbc_bench.toml"):
        shutil.copyfile(BENCH / name, tmp_path / name)
    dbc = tmp_path / "frames.csv"  # a DBC under a name ingest can write
    shutil.copyfile(BENCH / "ctcbc_bench.dbc", dbc)
    mapping = tmp_path / "ctcbc_bench.toml"
    mapping.write_text(mapping.read_text().replace('"ctcbc_bench.dbc"', '"frames.csv"'))
    before = _sha(dbc)
    code, _, err = cli("ingest", tmp_path / "ctcbc_bench.log.gz", "--mapping", mapping, "-o", dbc)
    assert code == 2 and _sha(dbc) == before
    _one_error_line(err, "was read by this command")
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def test_a_symlinked_output_replaces_its_target_and_keeps_the_link(cli, run, tmp_path):
    target, link = tmp_path / "real.json", tmp_path / "link.json"
    target.write_text("old")
    os.chmod(target, 0o640)
    link.symlink_to(target)
    code, _, err = cli("validate", run, "-q", "--json", link)
    assert code == 0, err
    assert link.is_symlink() and json.loads(target.read_text())["input"]["path"] == str(run)
    assert stat.S_IMODE(target.stat().st_mode) == 0o640  # the existing file's permissions kept


def test_a_fifo_is_written_in_place(run, tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    reader = subprocess.Popen(["cat", str(fifo)], stdout=subprocess.PIPE, text=True)
    res = subprocess.run([sys.executable, "-m", "hevval", "validate", str(run), "-q", "--json", str(fifo)],
                         capture_output=True, text=True, timeout=300)
    try:  # a FIFO replaced by a rename would leave the reader waiting forever
        text, _ = reader.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        reader.kill()
        reader.wait()
        pytest.fail("nothing was written into the FIFO")
    assert res.returncode == 0, res.stderr
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and json.loads(text)["input"]["path"] == str(run)


def test_dash_is_stdout_and_the_table_moves_to_stderr(cli, run):
    code, out, err = cli("validate", run, "--json", "-")
    assert code == 0
    assert json.loads(out)["input"]["path"] == str(run)
    assert "gates passed" in err


def test_an_interrupted_write_leaves_the_old_file_and_no_temporary(tmp_path):
    from hevval.core.atomic import atomic_path

    out = tmp_path / "out.txt"
    out.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(out) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed midway")
    assert out.read_text() == "old" and os.listdir(tmp_path) == ["out.txt"]


def test_a_new_command_gets_the_output_checks_by_construction(tmp_path):
    """A command registered later (either declaration style) is checked like the shipped ones."""
    import typer
    from typer.testing import CliRunner

    from hevval.core.atomic import write_text
    from hevval.cli._common import tidy_app

    sub = typer.Typer()

    @sub.command("plain")
    def plain(src: Path = typer.Argument(...), out: Optional[Path] = output_option("--out", help="Output.")):
        write_text(out, "new")

    @sub.command("annotated")
    def annotated(src: Path, out: Annotated[Optional[Path], output_option("--out", help="Output.", annotated=True)] = None):
        write_text(out, "new")

    tidy_app(sub)
    src = tmp_path / "in.txt"
    src.write_text("input")
    for name in ("plain", "annotated"):
        res = CliRunner().invoke(sub, [name, str(src), "--out", str(src)])
        assert res.exit_code == 2 and "refusing to overwrite an input" in res.stderr, res.output
        assert src.read_text() == "input"
        res = CliRunner().invoke(sub, [name, str(src), "--out", str(tmp_path / "o.txt")])
        assert res.exit_code == 0 and (tmp_path / "o.txt").read_text() == "new"
