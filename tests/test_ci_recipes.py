"""docs/ci.md: the GitHub Actions and GitLab CI recipes are valid YAML of the right shape, keep the
JUnit and HTML outputs as artefacts whatever the verdict, and their hevval commands run as
written in a repository laid out as they assume (``hevval example bench``)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from conftest import ROOT

DOC = ROOT / "docs" / "ci.md"


def _blocks() -> dict[str, dict]:
    """The YAML blocks of docs/ci.md, by the file each one is said to be."""
    text = DOC.read_text()
    out = {}
    for m in re.finditer(r"`([^`\n]+\.ya?ml)`:\s*\n\s*```yaml\n(.*?)```", text, re.S):
        out[m.group(1)] = yaml.safe_load(m.group(2))
    return out


def _shell_lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip() and not ln.strip().startswith("pip install")]


@pytest.fixture
def repo(tmp_path):
    """A repository as the recipes assume: the bench runs in bench/ (the shipped sample)."""
    res = subprocess.run([sys.executable, "-m", "hevval", "example", "bench"], cwd=tmp_path, capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr
    return tmp_path


def _run(script: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}:{env.get('PATH', '')}"  # this installation's hevval
    return subprocess.run(["bash", "-e", "-c", script], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=1200)


def _check_outputs(repo: Path, junits: list[str], htmls: list[str]) -> None:
    import junitparser

    for j in junits:
        xml = junitparser.JUnitXml.fromfile(str(repo / j))
        assert sum(1 for s in xml for _ in s) > 0, j  # test cases in it
    for h in htmls:
        assert (repo / h).read_text().startswith("<!DOCTYPE html>"), h
    assert (repo / "reports" / "results").is_dir()


def test_both_recipes_are_in_the_doc():
    assert set(_blocks()) == {".github/workflows/hevval.yml", ".gitlab-ci.yml"}


def test_github_actions_recipe_runs_as_written(repo):
    wf = _blocks()[".github/workflows/hevval.yml"]
    assert wf[True] == ["push", "pull_request"] or wf.get("on") == ["push", "pull_request"]  # YAML 1.1 reads on: as True
    (job,) = wf["jobs"].values()
    steps = job["steps"]
    upload = next(s for s in steps if str(s.get("uses", "")).startswith("actions/upload-artifact"))
    assert upload["if"] == "always()" and upload["with"]["path"] == "reports/"
    runs = [s for s in steps if "run" in s and "hevval" in s["run"] and "pip install" not in s["run"]]
    assert any("campaign validate" in s["run"] for s in runs)
    for step in runs:  # each step its own shell, as on the runner
        res = _run("\n".join(_shell_lines(step["run"])), repo)
        assert res.returncode == 0, (step["name"], res.stdout[-2000:], res.stderr[-2000:])
    text = " ".join(s["run"] for s in runs)
    junits = re.findall(r"--junit (\S+)", text)
    htmls = re.findall(r"--html (\S+)", text)
    assert all(p.startswith("reports/") for p in junits + htmls)  # all inside the uploaded folder
    _check_outputs(repo, junits, htmls)


def test_gitlab_ci_recipe_runs_as_written(repo):
    doc = _blocks()[".gitlab-ci.yml"]
    (job,) = doc.values()
    art = job["artifacts"]
    assert art["when"] == "always" and "reports/" in art["paths"]
    junits = art["reports"]["junit"]
    script = job["script"]
    assert any("campaign validate" in line for line in script)
    res = _run("\n".join(line for line in script if not line.startswith("pip install")), repo)
    assert res.returncode == 0, (res.stdout[-2000:], res.stderr[-2000:])
    htmls = re.findall(r"--html (\S+)", " ".join(script))
    assert sorted(re.findall(r"--junit (\S+)", " ".join(script))) == sorted(junits)
    _check_outputs(repo, junits, htmls)


def test_gitlab_recipe_fails_the_job_on_a_failed_gate_and_still_writes_every_report(repo):
    # a strict gate on the reference run: the job must end 1, after both commands wrote their files
    job = next(iter(_blocks()[".gitlab-ci.yml"].values()))
    (repo / "strict.toml").write_text("[fuel_rate]\nr2 = { min = 0.9999 }\n")
    script = [line.replace("hevval validate bench/ctcbc_bench.mcap", "hevval validate bench/ctcbc_bench.mcap "
                           "--gates strict.toml") for line in job["script"] if not line.startswith("pip install")]
    res = _run("\n".join(script), repo)
    assert res.returncode == 1, (res.stdout[-2000:], res.stderr[-2000:])
    for p in job["artifacts"]["reports"]["junit"]:
        assert (repo / p).is_file()
