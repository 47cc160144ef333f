"""Real CANedge logs (tests/data/css-canedge, see PROVENANCE.md): decoded values
must be physically sensible, and the MF4 and candump copies of one log equal."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hevval import ingest
from hevval.ingest import _canlog, mdf
from hevval.core.units import DIESEL_DENSITY

DATA = Path(__file__).parent / "data" / "css-canedge"
TRUCK = DATA / "j1939-truck-idle"
OBD2 = DATA / "obd2-car"
EV6 = DATA / "kia-ev6-uds"
RPM = 2 * np.pi / 60


@pytest.fixture(scope="module")
def truck():
    return ingest.read_raw(TRUCK / "11111111_00000012_00000001.MF4", dbc=TRUCK / "j1939_subset_handwritten.dbc")[0]


def _rate(s) -> float:
    return (s.t.size - 1) / (s.t[-1] - s.t[0])


def test_truck_idle_engine(truck):
    eng = truck.signals["EEC1.EngSpeed"]
    assert 600 < np.median(eng.v) < 700  # diesel idle, rpm
    assert eng.v.min() > 550 and eng.v.max() < 750
    assert _rate(eng) == pytest.approx(100, rel=0.02)  # EEC1 is sent every 10 ms
    fuel = truck.signals["LFE1.EngFuelRate"]
    assert 1.0 < np.median(fuel.v) < 5.0  # L/h of a heavy diesel at idle
    assert _rate(fuel) == pytest.approx(10, rel=0.02)  # LFE1: 100 ms
    speed = truck.signals["CCVS1.WheelBasedVehicleSpeed"]
    assert np.all(speed.v == 0)  # standing still
    assert _rate(speed) == pytest.approx(10, rel=0.02)
    assert 60 < np.median(truck.signals["ET1.EngCoolantTemp"].v) < 100  # degC, warm engine
    assert truck.extra["decode_errors"] == {}
    assert truck.extra["j1939_transport"]["bam_complete"] > 0  # DM1 etc. arrive as TP.BAM
    assert truck.start_time == pytest.approx(1635188454.0, abs=1)  # 2021-10-26 01:00:54+06:00


def test_truck_to_canonical_run():
    run = ingest.read(TRUCK / "11111111_00000012_00000001.MF4", mapping=TRUCK / "truck.toml")
    assert run.names == ["engine.fuel_rate", "engine.speed", "vehicle.speed"]
    assert 600 * RPM < np.median(run["engine.speed"]) < 700 * RPM
    fuel_lph = run["engine.fuel_rate"] / DIESEL_DENSITY * 1e3 * 3600
    assert 1.0 < np.median(fuel_lph) < 5.0
    assert run.duration > 100 and run.rate == pytest.approx(20)
    assert run.meta.extra["format"] == "mf4-can"


def test_truck_source_address_filter(tmp_path):
    m = tmp_path / "m.toml"
    m.write_text('[can]\nj1939_source_address = 0x55\n[channels]\n"engine.speed" = { source = "EEC1.EngSpeed", unit = "rpm" }\n')
    with pytest.raises(ingest.HevvalInputError, match=r"no frame decodable with j1939_subset_handwritten.dbc.*\d+ J1939 frames from other source addresses"):
        ingest.read(TRUCK / "11111111_00000012_00000001.MF4", mapping=m, dbc=TRUCK / "j1939_subset_handwritten.dbc")


def test_obd2_car():
    raw, _ = ingest.read_raw(OBD2 / "7512BE4D_00000427_00000001.MF4", dbc=OBD2 / "obd2_mode01_subset_handwritten.dbc")
    p = "OBD2_Mode01_Response_7E8."
    rpm = raw.signals[p + "S01PID0C_EngineRPM"].v
    assert 0 <= rpm.min() and rpm.max() < 7000 and 600 < np.median(rpm) < 3000
    speed = raw.signals[p + "S01PID0D_VehicleSpeed"].v
    assert 0 <= speed.min() and speed.max() < 200 and speed.max() > 30  # km/h: the car drove
    fuel = raw.signals[p + "S01PID5E_EngineFuelRate"].v
    assert 0 <= fuel.min() and fuel.max() < 50  # L/h of a passenger car
    assert np.all(raw.signals[p + "S01PID63_EngineReferenceTorque"].v == 250)  # Nm, a constant
    tq = raw.signals[p + "S01PID62_ActualEnginePercentTorque"].v
    assert -125 <= tq.min() and tq.max() <= 125
    # responses to PIDs the hand-written DBC lacks fail to decode: counted, not dropped
    assert raw.extra["decode_errors"]["OBD2_Mode01_Response_7E8"] > 0
    assert raw.extra["unknown_ids"]["0x7E0"] > 0  # the logger's requests
    run = ingest.read(OBD2 / "7512BE4D_00000427_00000001.MF4", mapping=OBD2 / "obd2.toml")
    assert run["vehicle.speed"].max() < 200 / 3.6


def test_ev6_mf4_and_candump_hold_the_same_frames():
    a, _ = mdf.read_frames(EV6 / "2F6913DB_00001089_00000001-63BEF5CD.MF4")
    b, _ = _canlog.read_frames(EV6 / "2F6913DB_00001089_00000001-63BEF5CD.candump.log")
    assert len(a) == len(b) == 4024
    assert sorted(a.buses) == sorted(b.buses) == ["can0", "can1"]
    # the same frames: per bus and ID, the same payloads in the same order at the same times
    # (across buses the order of near-simultaneous frames may differ by the clock resolution)
    start = 1673458915.0  # MF4 header: 2023-01-11 17:41:55 UTC
    la, lb = np.array(a.buses)[a.bus], np.array(b.buses)[b.bus]
    keys = sorted(set(zip(la.tolist(), a.id.tolist())))
    assert keys == sorted(set(zip(lb.tolist(), b.id.tolist())))
    for bus, fid in keys:
        sa, sb = (la == bus) & (a.id == fid), (lb == bus) & (b.id == fid)
        assert sa.sum() == sb.sum()
        np.testing.assert_array_equal(a.data[sa], b.data[sb])
        np.testing.assert_allclose(a.t[sa] + start, b.t[sb], atol=1e-4)


def test_truck_with_css_demo_dbc():
    """The CSS J1939 demo DBC marks its messages J1939PG per message (cantools' protocol)."""
    raw, _ = ingest.read_raw(TRUCK / "11111111_00000012_00000001.MF4", dbc=TRUCK / "CSS-Electronics-SAE-J1939-DEMO.dbc")
    assert 600 < np.median(raw.signals["EEC1.EngineSpeed"].v) < 700
    assert np.all(raw.signals["CCVS1.WheelBasedVehicleSpeed"].v == 0)
