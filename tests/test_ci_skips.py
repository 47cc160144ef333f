"""A test marked ``must_run_in_ci`` (the gates held to the paper's text) fails instead of skipping
when CI is set, so that CI cannot pass with the check unchecked; elsewhere it may skip."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

TEST = '''
import pytest

@pytest.mark.must_run_in_ci
def test_needs_the_paper():
    pytest.skip("../shared/paper not beside the checkout")

def test_plain_skip_is_a_skip():
    pytest.skip("not marked")
'''


def _run(tmp_path: Path, ci: str | None) -> subprocess.CompletedProcess:
    shutil.copy(HERE / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_x.py").write_text(TEST)
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci is not None:
        env["CI"] = ci
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rA", str(tmp_path)],
                          capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)


def test_a_marked_skip_fails_under_ci(tmp_path):
    p = _run(tmp_path, "true")
    assert p.returncode == 1, p.stdout
    assert "1 failed" in p.stdout and "1 skipped" in p.stdout and "skipped under CI=true" in p.stdout


def test_a_marked_skip_is_a_skip_outside_ci(tmp_path):
    p = _run(tmp_path, None)
    assert p.returncode == 0, p.stdout
    assert "2 skipped" in p.stdout
