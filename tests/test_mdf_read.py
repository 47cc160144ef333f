"""MF4: bus logging decoded like raw CAN (checked against asammdf's own
decoder), ordinary channel files by name, and the bad MF4 inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hevval import ingest
from hevval.cli import app
from hevval.core.errors import HevvalInputError

DATA = Path(__file__).parent / "data" / "css-canedge"
OBD2 = DATA / "obd2-car"
EV6 = DATA / "kia-ev6-uds" / "2F6913DB_00001089_00000001-63BEF5CD.MF4"


def test_bus_logging_equals_asammdf_extract(tmp_path):
    """asammdf's extract_bus_logging is an independent decoder of the same file."""
    from asammdf import MDF

    mf4 = OBD2 / "7512BE4D_00000427_00000001.MF4"
    dbc = OBD2 / "obd2_mode01_subset_handwritten.dbc"
    raw, _ = ingest.read_raw(mf4, dbc=dbc)
    with MDF(str(mf4)) as m:
        ref = m.extract_bus_logging({"CAN": [(str(dbc), 0)]})
        checked = 0
        for name in ("S01PID0C_EngineRPM", "S01PID0D_VehicleSpeed", "S01PID5E_EngineFuelRate",
                     "S01PID62_ActualEnginePercentTorque", "S01PID63_EngineReferenceTorque"):
            want = ref.get(name)
            got = raw.signals[f"OBD2_Mode01_Response_7E8.{name}"]
            np.testing.assert_allclose(got.t, want.timestamps, rtol=0, atol=1e-9, err_msg=name)
            np.testing.assert_allclose(got.v, np.asarray(want.samples, dtype=float), rtol=1e-12, err_msg=name)
            checked += 1
        # asammdf also decodes the plain signals of responses whose PID the DBC lacks;
        # hevval (like cantools) fails those frames and counts them instead
        pid = raw.signals["OBD2_Mode01_Response_7E8.PID"]
        assert ref.get("PID").samples.size == pid.v.size + raw.extra["decode_errors"]["OBD2_Mode01_Response_7E8"]
    assert checked == 5


def _channels_mf4(path: Path):
    from asammdf import MDF, Signal

    t = np.arange(0, 10, 0.01)
    t2 = np.arange(0, 10, 0.1)
    with MDF(version="4.10") as m:
        m.append([Signal(2000 + 1000 * np.sin(t), t, name="EngSpeed", unit="rpm"),
                  Signal(3.6 * t, t, name="VehSpd", unit="km/h")])
        m.append([Signal((t2 > 5).astype(np.uint8) + 1, t2, name="GearActual", unit="")])
        m.save(str(path), overwrite=True)


def test_ordinary_channels_by_name(tmp_path):
    p = tmp_path / "bench.mf4"
    _channels_mf4(p)
    raw, _ = ingest.read_raw(p)
    assert set(raw.signals) == {"EngSpeed", "VehSpd", "GearActual"}
    assert raw.extra["units"] == {"EngSpeed": "rpm", "VehSpd": "km/h", "GearActual": ""}
    assert raw.format == "mf4"
    m = tmp_path / "bench.toml"
    m.write_text('[channels]\n"engine.speed" = { source = "EngSpeed", unit = "rpm" }\n'
                 '"vehicle.speed" = { source = "VehSpd", unit = "km/h" }\n'
                 '"amt.gear" = { source = "GearActual" }\n')
    run = ingest.read(p, mapping=m, rate=10)
    np.testing.assert_allclose(run["vehicle.speed"], run.t, atol=1e-9)  # 3.6 km/h per s = 1 m/s^2
    assert run.kinds["amt.gear"] == "discrete" and set(np.unique(run["amt.gear"])) == {1.0, 2.0}


def test_mf4_with_neither_can_nor_channels(tmp_path):
    from asammdf import MDF

    p = tmp_path / "empty.mf4"
    with MDF(version="4.10") as m:
        m.save(str(p), overwrite=True)
    with pytest.raises(HevvalInputError, match="empty.mf4: MF4 has neither a CAN_DataFrame group nor numeric channels"):
        ingest.read(p)
    res = CliRunner().invoke(app, ["ingest", str(p), "-o", str(tmp_path / "o.csv")])
    assert res.exit_code == 2 and "empty.mf4" in res.output + getattr(res, "stderr", "")


def test_mf4_can_without_dbc():
    with pytest.raises(HevvalInputError, match="MF4 holds raw CAN frames .*give --dbc"):
        ingest.read(EV6)


def test_not_an_mdf(tmp_path):
    p = tmp_path / "junk.mf4"
    p.write_bytes(b"definitely not MDF" * 10)
    with pytest.raises(HevvalInputError, match="junk.mf4: not a readable MDF file"):
        ingest.read(p)
