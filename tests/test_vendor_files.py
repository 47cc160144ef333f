"""Vendor files as they come (issue 20, items 1-3): a DBC named from a shared folder, a
UDS response longer than its DBC declares, and "no samples" errors that say what happened
to the frames.  The held-out vendor files are not in the repo: each defect is rebuilt in
the test from the real EV6 log (tests/data/css-canedge) or from frames the test makes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hevval import ingest
from hevval.cli import app
from hevval.core.errors import HevvalInputError

EV6 = Path(__file__).parent / "data" / "css-canedge" / "kia-ev6-uds"
EV6_LOG = EV6 / "2F6913DB_00001089_00000001-63BEF5CD.candump.log"
EV6_DBC = EV6 / "kia_ev6_bms_uds_handwritten.dbc"
CHANNELS = ('[channels]\n"battery.soc" = { source = "BMS_UDS_Response_7EC.SOC_BMS" }\n'
            '"battery.current" = { source = "BMS_UDS_Response_7EC.BatteryCurrent", sign = -1 }\n'
            '"battery.voltage" = { source = "BMS_UDS_Response_7EC.BatteryDCVoltage" }\n')


# ----------------------------------------------------------------------------- item 3: where labs keep DBCs
def _lab(tmp_path: Path, dbc_name: str) -> Path:
    """lab/mappings/ev6.toml naming a DBC in lab/dbc/ (the mapping's folder holds no DBC)."""
    (tmp_path / "lab" / "dbc").mkdir(parents=True)
    (tmp_path / "lab" / "mappings").mkdir()
    (tmp_path / "lab" / "dbc" / "kia.dbc").write_bytes(EV6_DBC.read_bytes())
    m = tmp_path / "lab" / "mappings" / "ev6.toml"
    m.write_text(f'[can]\ndbc = ["{dbc_name}"]\n[can.isotp]\npairs = [[0x7E4, 0x7EC]]\n' + CHANNELS)
    return m


@pytest.mark.parametrize("name", ["../dbc/kia.dbc", "ABSOLUTE"])
def test_a_mapping_names_a_dbc_in_a_shared_folder(tmp_path, name):
    if name == "ABSOLUTE":
        name = str(tmp_path / "lab" / "dbc" / "kia.dbc")
    m = _lab(tmp_path, name)
    cwd = os.getcwd()
    os.chdir(tmp_path)  # relative to the mapping's folder, not to where hevval runs
    try:
        run = ingest.read(EV6_LOG, mapping=m)
    finally:
        os.chdir(cwd)
    ref = ingest.read(EV6_LOG, mapping=m, dbc=EV6_DBC)
    for ch in ("battery.soc", "battery.current", "battery.voltage"):
        np.testing.assert_array_equal(run[ch], ref[ch])
    assert run.meta.extra["dbc"] == [str((tmp_path / "lab" / "dbc" / "kia.dbc").resolve())]


@pytest.mark.parametrize("name, expect", [
    ("../dbc/none.dbc", "[can] dbc: DBC file ../dbc/none.dbc not found"),
    ("/dev/zero", "not a regular file"),
    ("../dbc", "DBC file is a directory"),
    ("/etc/passwd", "not a readable DBC file"),
    ("../dbc/\x1b[31mred.dbc", "\\x1b[31mred.dbc not found"),
])
def test_the_guards_that_matter_stay(tmp_path, name, expect):
    m = _lab(tmp_path, name.replace("\x1b", "\\u001b"))
    with pytest.raises(HevvalInputError) as e:
        ingest.read(EV6_LOG, mapping=m)
    assert expect in str(e.value) and "root:" not in str(e.value) and "\x1b" not in str(e.value)


def test_a_dbc_over_the_size_cap_is_refused(tmp_path, monkeypatch):
    m = _lab(tmp_path, "../dbc/kia.dbc")
    monkeypatch.setenv("HEVVAL_MAX_DATA_FILE", "100")
    with pytest.raises(HevvalInputError, match="over the limit of 100 bytes"):
        ingest.read(EV6_LOG, mapping=m)
