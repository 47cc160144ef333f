"""The README stays true to the code."""

from conftest import ROOT


def test_readme_channel_table_is_generated_from_channels():
    from hevval.core.channels import markdown_table

    assert markdown_table() in (ROOT / "README.md").read_text()


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert "python -m pytest -q" in ci and "python -m pytest -q" in readme
