"""`hevval ems maps` (the paper's Figs. 7-9) against the rules the figures are made of."""

import numpy as np
import pytest


@pytest.fixture(scope="module")
def lines(vehicle):
    from hevval.ems.maps import shift_lines

    return shift_lines(vehicle, mu=2.6, soc=0.6, pedal=[0.3, 1.0], dv=0.5)


def test_regulated_lines_are_the_shift_rpm_over_each_gears_speed_ratio(vehicle, lines):
    sh = vehicle.raw["shift"]
    k = vehicle.amt.ratios * vehicle.body.final_drive_ratio / vehicle.body.wheel_radius
    for j, p in enumerate(lines.pedal):
        up_rpm = np.interp(p, sh["pedal"], sh["upshift_rpm"])
        for g in range(len(k) - 1):
            # at the upshift speed the input shaft in gear g turns at the upshift rpm
            assert lines.regulated_up[g, j] * k[g] * 30 / np.pi == pytest.approx(up_rpm, rel=1e-12)
    assert np.all(np.diff(lines.regulated_up, axis=0) > 0)  # higher gears shift at higher speeds


def test_ecms_upshift_line_is_where_t_ecms_first_leaves_the_gear(vehicle, lines):
    from hevval.ems.maps import t_ecms_choice

    k = vehicle.amt.ratios * vehicle.body.final_drive_ratio / vehicle.body.wheel_radius
    e, m = vehicle.engine, vehicle.motor
    j, p = 1, 1.0
    found = 0
    for g in range(1, len(k)):
        v = lines.ecms_up[g - 1, j]
        if np.isnan(v):
            continue
        found += 1

        def choice(speed):
            w = k[g - 1] * speed
            dem = p * (float(e.full_load(min(max(w, e.idle_speed), e.max_speed))) + float(m.max_torque(w)))
            return t_ecms_choice(vehicle, dem, g, speed, 2.6, 0.6)[0]

        assert choice(v) > g  # T-ECMS asks for a higher gear at the line ...
        assert choice(v - 0.5) <= g  # ... and not one sweep step below it
    assert found >= 3


def test_cli_prints_the_lines_and_writes_the_page(tmp_path, cli):
    code, out, err = cli("ems", "maps", "--html", tmp_path / "maps.html")
    assert code == 0, err
    assert "1->2 regulated" in out and "T*_dem at" in out
    page = (tmp_path / "maps.html").read_text()
    assert "<script" in page and "http://" not in page.split("<body")[0]
    code, out, err = cli("ems", "maps", "--html", tmp_path / "maps.txt")
    assert code == 2
