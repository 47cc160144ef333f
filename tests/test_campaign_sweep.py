"""Parameter sweeps: each variant is the base vehicle with vehicle.toml edited, simulated as
``simulate()`` would simulate that edited vehicle; physics checks on the variants."""

import shutil
import tomllib

import numpy as np
import pytest

from hevval.core.errors import HevvalInputError


def test_edit_vehicle_toml_changes_only_the_named_values():
    from hevval.campaign.sweep import edit_vehicle_toml
    from hevval.models.params import default_vehicle_dir

    text = (default_vehicle_dir() / "vehicle.toml").read_text()
    edited = edit_vehicle_toml(text, {"body.mass_kg": 16000, "battery.capacity_Ah": 12.5, "driver.new_gain": 2})
    a, b = tomllib.loads(text), tomllib.loads(edited)
    assert b["body"]["mass_kg"] == 16000.0 and b["battery"]["capacity_Ah"] == 12.5
    assert b["driver"]["new_gain"] == 2.0
    b["body"]["mass_kg"], b["battery"]["capacity_Ah"] = a["body"]["mass_kg"], a["battery"]["capacity_Ah"]
    del b["driver"]["new_gain"]
    assert a == b  # nothing else moved
    import difflib

    diff = [d for d in difflib.ndiff(text.splitlines(), edited.splitlines()) if d[:1] in "+-"]
    assert [d[0] for d in diff].count("-") == 2 and [d[0] for d in diff].count("+") == 3
    assert all("# Table 1" in d for d in diff if "mass_kg" in d or "capacity_Ah" in d)  # comments kept


def _sweep_file(tmp_path, grid: str, cycles='["ece15"]', extra=""):
    p = tmp_path / "sweep.toml"
    p.write_text(f"cycles = {cycles}\nmu = 2.6\n{extra}\n[grid]\n{grid}\n")
    return p


@pytest.mark.parametrize("grid, cycles, extra, msg", [
    ('"body.mass" = [1]', '["ece15"]', "", "is not a vehicle.toml key"),
    ('"body.mass_kg" = { start = 1, stop = 2, num = 0 }', '["ece15"]', "", "num must be an integer"),
    ('"body.mass_kg" = ["heavy"]', '["ece15"]', "", "finite numbers"),
    ('"body.mass_kg" = [15000]', '["no_such_cycle"]', "", "no_such_cycle"),
    ('"body.mass_kg" = [15000]', '["ece15"]', "soc0 = 2", "soc0"),
    ('"body.mass_kg" = [15000]', '["ece15"]', "colour = 1", "unknown key"),
])
def test_bad_sweep_files_are_refused(tmp_path, grid, cycles, extra, msg):
    from hevval.campaign.sweep import load_sweep

    with pytest.raises(HevvalInputError, match=msg):
        load_sweep(_sweep_file(tmp_path, grid, cycles, extra))


def test_linspace_grid_and_cartesian_product(tmp_path):
    from hevval.campaign.sweep import load_sweep

    sw = load_sweep(_sweep_file(tmp_path, '"body.mass_kg" = { start = 14000, stop = 18000, num = 3 }\n'
                                            '"battery.capacity_Ah" = [10, 12]', cycles='["ece15", "hwfet"]'))
    assert sw.points == tuple((m, c) for m in (14000.0, 16000.0, 18000.0) for c in (10.0, 12.0))
    assert len(sw.items()) == 12


def test_variant_equals_simulate_on_the_edited_vehicle_and_physics_holds(tmp_path):
    from hevval.campaign.sweep import edit_vehicle_toml, load_sweep, simulate_job
    from hevval.metrics.energy import energy_stats
    from hevval.models.params import default_vehicle_dir
    from hevval.sim.simulate import simulate

    sw = load_sweep(_sweep_file(tmp_path, '"body.mass_kg" = [13000, 18000]'))
    rows = [simulate_job(it, sw.settings)[0] for it in sw.items()]
    assert [r["status"] for r in rows] == ["ok", "ok"]
    veh = tmp_path / "heavy"
    shutil.copytree(default_vehicle_dir(), veh)
    (veh / "vehicle.toml").write_text(edit_vehicle_toml((veh / "vehicle.toml").read_text(), {"body.mass_kg": 18000}))
    ref = simulate("ece15", vehicle=veh, mu=2.6)
    heavy = rows[1]
    assert heavy["fuel_l_per_100km"] == ref.summary.fuel_l_per_100km
    assert heavy["soc_final"] == ref.summary.soc_final
    assert heavy["energy.motor_generated"] == energy_stats(ref.run.t, ref.run.data)["motor_generated"]
    # physics: a heavier bus burns more fuel at the same mu and regenerates more when braking
    assert rows[1]["fuel_l_per_100km"] > rows[0]["fuel_l_per_100km"]
    assert rows[1]["energy.motor_generated"] > rows[0]["energy.motor_generated"]
    # the balance closes: the residual (~1e-9 of the inputs) is the brake work of the steps where
    # the bus comes to rest within a step (docs/simulate.md, energy bookkeeping)
    assert all(abs(r["balance_relative"]) < 1e-6 for r in rows)


def test_cli_sweep_writes_rows_and_skips_on_rerun(tmp_path, cli):
    from hevval.campaign.results import read_results

    sweep = _sweep_file(tmp_path, '"battery.capacity_Ah" = [9, 13]')
    code, out, err = cli("campaign", "simulate", "--sweep", sweep, "-o", tmp_path / "res", "--workers", "1")
    assert code == 0, err
    df = read_results(tmp_path / "res", kind="simulate")
    assert sorted(df["param.battery.capacity_Ah"]) == [9.0, 13.0] and set(df["cycle"]) == {"ece15"}
    small, big = (df.sort_values("param.battery.capacity_Ah")["soc_final"] - 0.6).abs()
    assert np.isfinite([small, big]).all()
    code, out, err = cli("campaign", "simulate", "--sweep", sweep, "-o", tmp_path / "res", "--workers", "1")
    assert code == 0 and "2 already done" in out
    code, out, err = cli("campaign", "validate", str(tmp_path / "*.toml"), "-o", tmp_path / "res")
    assert code == 2 and "simulate results" in err  # a sweep folder is not a validation folder
