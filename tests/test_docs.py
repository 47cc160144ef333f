"""The README stays true to the code."""

from conftest import ROOT


def test_readme_channel_table_is_generated_from_channels():
    from hevval.core.channels import markdown_table

    assert markdown_table() in (ROOT / "README.md").read_text()


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert "python -m pytest -q" in ci and "python -m pytest -q" in readme


def test_the_readme_real_bev_example_runs_exactly_as_written(tmp_path):
    """Issue 20 item 10: every line of the README's real-BEV block, as written, from a folder
    that has the repository's datasets/ (so the outputs land in tmp_path): exit 0 each."""
    import os
    import shlex

    from typer.testing import CliRunner

    from hevval.cli import app

    text = (ROOT / "README.md").read_text()
    block = text.split("<!-- real-BEV example -->")[1].split("<!-- end real-BEV example -->")[0]
    lines = [ln for ln in block.splitlines() if ln.startswith("hevval ")]
    assert len(lines) == 4
    (tmp_path / "datasets").symlink_to(ROOT / "datasets")
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        for ln in lines:
            res = CliRunner().invoke(app, shlex.split(ln)[1:])
            assert res.exit_code == 0, (ln, res.stdout[-2000:], res.stderr[-2000:])
    finally:
        os.chdir(cwd)
    assert (tmp_path / "bev_pack" / "vehicle.toml").is_file() and (tmp_path / "bev_roadload" / "vehicle.toml").is_file()
