"""Exit codes mean one thing each (issue 10 item 1): every command, with a fault raised
inside each layer it goes through, exits 3 with one line and no traceback.

The fault injector is a ``sys.settrace`` hook that raises at the first Python call into
the chosen layer's code, so the error comes from deep inside real work, not from a mock.
A command registered without an entry in ``INVOCATIONS`` fails
``test_every_command_has_an_invocation``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from conftest import ROOT, SAMPLE

from hevval.cli import app

BENCH = ROOT / "datasets" / "bench"
BEV = ROOT / "datasets" / "realdata" / "motives_bev"

# layer -> predicate on (module name, function name) of a Python frame being entered
LAYERS = {
    "reader": lambda mod, fn: mod.startswith(("hevval.ingest", "hevval.ingest.survey")),
    "model": lambda mod, fn: mod.startswith("hevval.models"),
    "metric": lambda mod, fn: mod.startswith(("hevval.metrics", "hevval.validation.drivability_of_run")),
    "reporter": lambda mod, fn: mod.startswith("hevval.report") or mod == "hevval.validation.compare" and fn == "to_dict",
    "writer": lambda mod, fn: mod == "hevval.core.atomic" and fn == "atomic_path",
    "simulator": lambda mod, fn: mod.startswith("hevval.sim"),
    # the first call into hevval.sim.cache raises, so `cache clear` under test never empties the real cache
    "cache": lambda mod, fn: mod == "hevval.sim.cache",
}


def _invocations(tmp: Path) -> dict[str, tuple[list[str], tuple[str, ...]]]:
    """command -> (arguments, the layers it runs through)."""
    vehicle = tmp / "vehicle"  # copied by _prepare: ecms-tables writes into it
    return {
        "validate": (["validate", BENCH / "ece15_bench.mcap", "-q", "--json", tmp / "v.json"],
                     ("reader", "model", "metric", "reporter", "writer")),
        "compare": (["compare", BENCH / "ece15_bench.mcap", BENCH / "ece15_bench.mcap", "--json", tmp / "c.json"],
                    ("reader", "metric", "reporter", "writer")),
        "cycles": (["cycles"], ("simulator",)),
        "drivability": (["drivability", BENCH / "ece15_bench.mcap", "--json", tmp / "d.json"],
                        ("reader", "metric", "writer")),
        "ecms-tables": (["ecms-tables", "--vehicle", vehicle], ("model", "simulator", "writer")),
        "emulate": (["emulate", "--cycle", "ece15", "-o", tmp / "e.csv"], ("model", "simulator", "reader", "writer")),
        "ingest": (["ingest", BENCH / "ece15_bench.mcap", "-o", tmp / "i.csv"], ("reader", "writer")),
        "inspect": (["inspect", BENCH / "ece15_bench.mcap"], ("reader",)),
        "example": (["example", tmp / "ex"], ("writer",)),
        "init": (["init", BENCH / "ece15_bench.mcap", "-o", tmp / "m.toml"], ("reader", "writer")),
        "simulate": (["simulate", "--cycle", "ece15", "-o", tmp / "s.csv"], ("model", "simulator", "reader", "writer")),
        # campaign tasks run in worker processes, where a bug is the run's row (tests/test_campaign.py);
        # these are the layers the campaign itself runs in-process
        "campaign validate": (["campaign", "validate", BENCH / "ece15_bench.mcap", "-o", tmp / "camp", "--workers", "1",
                               "--html", tmp / "camp.html"], ("model", "writer", "reporter")),
        "campaign simulate": (["campaign", "simulate", "--sweep", tmp / "sweep.toml", "-o", tmp / "sweep", "--workers",
                               "1"], ("model", "simulator", "writer")),
        "campaign report": (["campaign", "report", tmp / "results", "--html", tmp / "trend.html"], ("reporter", "writer")),
        "ems dp": (["ems", "dp", "--cycle", "ece15", "--soc-points", "21", "--splits", "5", "--json", tmp / "dp.json"],
                   ("model", "simulator", "writer")),
        "ems compare": (["ems", "compare", "--cycles", "ece15"], ("model", "simulator")),
        "ems maps": (["ems", "maps", "--html", tmp / "maps.html"], ("model", "simulator", "writer")),
        "cache info": (["cache", "info"], ("cache",)),
        "cache clear": (["cache", "clear"], ("cache",)),
        "identify battery": (["identify", "battery", BEV / "10_NYCC_1.csv.gz", "--mapping", BEV / "mapping.toml",
                              "--capacity-ah", "150", "--model", "rint", "-o", tmp / "pack", "--json", tmp / "id.json"],
                             ("reader", "model", "writer")),
        "identify roadload": (["identify", "roadload", BENCH / "ece15_bench.mcap", "--base", vehicle, "-o", tmp / "rl",
                               "--json", tmp / "rl.json"],
                              ("reader", "model", "writer")),
        "identify fuel-meter": (["identify", "fuel-meter", BENCH / "ece15_bench.mcap", "--base", vehicle,
                                 "-o", tmp / "fm", "--json", tmp / "fm.json"], ("reader", "model", "writer")),
    }


def _prepare(tmp: Path) -> None:
    shutil.copytree(ROOT / "datasets" / "vehicles" / "reference_bus", tmp / "vehicle")
    (tmp / "sweep.toml").write_text('cycles = ["ece15"]\nmu = 2.6\n[grid]\n"body.mass_kg" = [15000]\n')
    from hevval.campaign import job, results

    folder = results.open_for_writing(tmp / "results", "validate")  # a results folder of one row
    w = results.PartWriter(folder, results.new_campaign_id(), job.COLUMNS)
    w.add([{**job.error_row("r.mcap", None, "error: r.mcap: unreadable", job.ValidateSettings()), "check": "soc"}])
    w.flush()


def _commands(typer_app, prefix=()) -> set[str]:
    names = set()
    for info in typer_app.registered_commands:
        names.add(" ".join((*prefix, info.name or info.callback.__name__.replace("_", "-"))))
    for group in typer_app.registered_groups:
        names |= _commands(group.typer_instance, (*prefix, group.name))
    return names


class InjectedFault(RuntimeError):
    pass


def _run_with_fault(args, layer: str, exc=InjectedFault):
    match = LAYERS[layer]
    fired = []

    def tracer(frame, event, arg):
        if event == "call" and not fired and match(frame.f_globals.get("__name__", ""), frame.f_code.co_name):
            fired.append(f"{frame.f_globals['__name__']}.{frame.f_code.co_name}")
            sys.settrace(None)
            raise exc(f"injected fault in the {layer}")
        return None

    sys.settrace(tracer)
    try:
        res = CliRunner().invoke(app, [str(a) for a in args])
    finally:
        sys.settrace(None)
    return res, fired


def test_every_command_has_an_invocation(tmp_path):
    assert _commands(app) == set(_invocations(tmp_path)), \
        "a command without an entry in INVOCATIONS (tests/test_exit_codes.py) is not checked for exit code 3"


def test_every_layer_is_exercised(tmp_path):
    used = {layer for _, layers in _invocations(tmp_path).values() for layer in layers}
    assert used == set(LAYERS)


@pytest.mark.parametrize("command", sorted(_invocations(Path("unused"))))
def test_a_fault_in_any_layer_is_exit_3_in_one_line(command, tmp_path):
    _prepare(tmp_path)
    args, layers = _invocations(tmp_path)[command]
    for layer in layers:
        res, fired = _run_with_fault(args, layer)
        assert fired, f"{command}: the injector never reached the {layer}"
        # the one-time notice that the simulator is being compiled for this machine is not an error line
        err = "\n".join(l for l in res.stderr.strip().splitlines() if not l.startswith("compiling the simulator"))
        assert res.exit_code == 3, (command, layer, fired, res.exit_code, err, res.stdout[-500:])
        assert "Traceback" not in res.stdout + res.stderr
        assert len(err.splitlines()) == 1, err
        assert err.startswith(f"hevval hit a bug: InjectedFault: injected fault in the {layer} - please report"), err
        assert err.endswith("--debug shows the traceback")


def test_debug_shows_the_traceback_and_still_exits_3(tmp_path):
    args, _ = _invocations(tmp_path)["ingest"]
    res, fired = _run_with_fault(["--debug", *args], "reader")
    assert fired and res.exit_code == 3
    assert "Traceback (most recent call last)" in res.stderr and "InjectedFault" in res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith("hevval hit a bug: ")


def test_ctrl_c_is_exit_130(tmp_path):
    args, _ = _invocations(tmp_path)["validate"]
    res, fired = _run_with_fault(args, "metric", KeyboardInterrupt)
    assert fired and res.exit_code == 130
    assert res.stderr.strip() == "interrupted"


def test_usage_errors_are_exit_2(cli):
    assert cli("validate", SAMPLE, "--rate", "abc")[0] == 2
    assert cli("validate", SAMPLE, "--no-such-option")[0] == 2
    assert cli("no-such-command")[0] == 2


_FAULTY_MAIN = """
import sys
from hevval.cli import main

def tracer(frame, event, arg):
    if event == "call" and frame.f_globals.get("__name__", "").startswith("hevval.ingest"):
        sys.settrace(None)
        raise RuntimeError("injected fault")

sys.settrace(tracer)
main(sys.argv[1:])
"""


@pytest.mark.parametrize("how", ["plain", "--debug after the command", "--debug before", "HEVVAL_DEBUG=1"])
def test_entry_point_debug_anywhere_or_from_the_environment(how, tmp_path):
    """The console entry point (``main``): ``--debug`` before or after the command, or
    ``HEVVAL_DEBUG=1``, adds the traceback; without them the bug is one line."""
    args = ["ingest", str(BENCH / "ece15_bench.mcap"), "-o", str(tmp_path / "o.csv")]
    if how == "--debug after the command":
        args.append("--debug")
    elif how == "--debug before":
        args.insert(0, "--debug")
    env = {**os.environ, "HEVVAL_DEBUG": "1" if how == "HEVVAL_DEBUG=1" else ""}
    res = subprocess.run([sys.executable, "-c", _FAULTY_MAIN, *args], capture_output=True, text=True, env=env)
    assert res.returncode == 3, res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("hevval hit a bug: RuntimeError: injected fault - please report")
    if how == "plain":
        assert res.stderr.strip() == last
    else:
        assert "Traceback (most recent call last)" in res.stderr
    assert not (tmp_path / "o.csv").exists()


def test_version():
    res = subprocess.run([sys.executable, "-m", "hevval", "--version"], capture_output=True, text=True)
    from hevval import __version__
    assert res.returncode == 0 and res.stdout == f"hevval {__version__}\n"


def test_a_command_module_that_fails_to_load_is_exit_3_and_the_others_work():
    import typer

    from hevval.cli import _broken_module
    from hevval.cli._common import tidy_app

    sub = typer.Typer()
    sub.command("broken")(_broken_module("broken", ImportError("No module named 'missing_dep'")))

    @sub.command("fine")
    def fine() -> None:
        print("ok")

    tidy_app(sub)
    res = CliRunner().invoke(sub, ["broken"])
    assert res.exit_code == 3 and len(res.stderr.strip().splitlines()) == 1
    assert "hevval.cli.broken failed to load: ImportError: No module named 'missing_dep'" in res.stderr
    res = CliRunner().invoke(sub, ["fine"])
    assert res.exit_code == 0 and res.stdout == "ok\n"
