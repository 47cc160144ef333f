"""The emulated bench: realistic misfit for the right reasons, each effect switchable, deterministic."""

from dataclasses import fields

import numpy as np
import pytest

from hevval.emulate.battery import RcBattery, simulate_rc
from hevval.emulate.bench import emulate
from hevval.emulate.truth import Imperfections
from hevval.models import battery as rint
from hevval.validation.pipeline import validate

CYCLE = "ece15"


@pytest.fixture(scope="module")
def nominal(vehicle=None):
    from hevval.models.params import default_vehicle_dir, load_vehicle

    return load_vehicle(default_vehicle_dir())


def metrics(imp, nominal, seed=3):
    run = emulate(CYCLE, seed=seed, imperfections=imp).to_run(20.0)
    return {c.name: c.metrics for c in validate(run, nominal).checks}


@pytest.fixture(scope="module")
def perfect(nominal):
    return metrics(Imperfections.none(), nominal)


def test_perfect_bench_fits_the_nominal_model(perfect):
    for name, m in perfect.items():
        assert m.r2 > 0.99, name
        assert abs(m.slope - 1) < 0.02, name


# each effect alone, against the perfect bench: the metric it should spoil
EFFECTS = [
    ("perturb", "soc", "slope_error"),
    ("rc_battery", "battery_voltage", "rmse"),
    ("compliance", "amt_torque", "rmse"),
    ("engine_delay", "amt_torque", "rmse"),
    # (clutch_friction and drops: shown where they live, below; the checks are nearly blind to them)
    ("ripple", "amt_torque", "rmse"),
    ("noise", "battery_voltage", "rmse"),
    ("quantisation", "soc", "rmse"),
    ("offsets", "amt_torque", "abs_offset"),
    ("fuel_meter_lag", "fuel_rate", "rmse"),
    ("clock_offset", "battery_current", "rmse"),
]


def _only(effect: str) -> Imperfections:
    return Imperfections(**{f.name: (f.name == effect) for f in fields(Imperfections) if f.type in ("bool", bool)})


def test_lost_frames_show_in_the_frame_counts():
    """A lost frame of a 20-50 Hz CAN message moves a 20 Hz fit less than where the grid falls
    between the stamps does (each check's grid starts at its own channels' first sample, which a
    lost first frame moves), so the effect is shown where it lives: the frames logged."""
    on = emulate(CYCLE, seed=3, imperfections=_only("drops"))
    off = emulate(CYCLE, seed=3, imperfections=Imperfections.none())
    lost = {ms.stream.name: ms.stamps.size for ms in off.streams}
    got = {ms.stream.name: ms.stamps.size for ms in on.streams}
    assert any(got[k] < lost[k] for k in lost) and all(got[k] <= lost[k] for k in lost)


def test_clutch_friction_shows_in_the_true_clutch_torque():
    """+5 % kinetic friction at low slip acts only while the clutch slips, a small share of a cycle,
    and there it can bring the plant closer to the model's clutch curve: the amt_torque check is
    nearly blind to it (docs/emulate.md).  It shows in the true plant's clutch torque while slipping."""
    on = emulate(CYCLE, seed=3, imperfections=_only("clutch_friction")).truth.run
    off = emulate(CYCLE, seed=3, imperfections=Imperfections.none()).truth.run
    slip = (on["clutch.state"] == 1) & (off["clutch.state"] == 1)
    assert slip.any() and not np.allclose(on["clutch.torque"][slip], off["clutch.torque"][slip], rtol=1e-3)


def _value(m, how):
    if how == "slope_error":
        return abs(m.slope - 1)
    if how == "abs_offset":
        return abs(m.offset)
    return m.rmse


@pytest.mark.parametrize("effect,check,how", EFFECTS)
def test_each_effect_moves_its_metric_away_from_a_perfect_fit(effect, check, how, nominal, perfect):
    imp = Imperfections(**{f.name: (f.name == effect) for f in fields(Imperfections) if f.type in ("bool", bool)})
    got = metrics(imp, nominal)
    # a clear worsening; jitter and lost frames of 20-50 Hz CAN messages are small effects by nature
    margin = 1.0 if how == "rmse_strict" else 1.05
    assert _value(got[check], how) > _value(perfect[check], how) * margin + 1e-12, (effect, got[check], perfect[check])


def test_jitter_shows_in_the_frame_timing():
    """Stamping jitter of a 50 Hz CAN frame is about a millisecond: far below what moves a
    20 Hz fit beyond its resampling error, so its effect is shown where it lives, in the timing."""
    flags = {f.name: False for f in fields(Imperfections) if f.type in ("bool", bool)}
    on = emulate(CYCLE, seed=3, imperfections=Imperfections(**{**flags, "jitter": True}))
    off = emulate(CYCLE, seed=3, imperfections=Imperfections(**flags))
    eec_on = next(ms for ms in on.streams if ms.stream.name == "EEC")
    eec_off = next(ms for ms in off.streams if ms.stream.name == "EEC")
    assert np.std(np.diff(eec_off.stamps)) < 1e-6
    assert 2e-4 < np.std(np.diff(eec_on.stamps)) < 2e-3
    # the values are the same samples, only stamped later
    np.testing.assert_array_equal(eec_on.values["engine.speed"], eec_off.values["engine.speed"])


def test_hysteresis_adds_to_the_rc_battery_error(nominal):
    rc_only = Imperfections.none().__class__(**{**{f.name: False for f in fields(Imperfections) if f.type in ("bool", bool)},
                                                 "rc_battery": True})
    with_h = Imperfections.none().__class__(**{**{f.name: False for f in fields(Imperfections) if f.type in ("bool", bool)},
                                                "rc_battery": True, "hysteresis": True})
    assert metrics(with_h, nominal)["battery_voltage"].rmse > metrics(rc_only, nominal)["battery_voltage"].rmse


def test_the_papers_observations_reappear(nominal):
    """Battery voltage fits worse than SOC; fuel rate has a poor R^2, fuel consumption still agrees."""
    log = emulate(CYCLE, seed=3)
    res = validate(log.to_run(20.0), nominal)
    m = {c.name: c.metrics for c in res.checks}
    assert m["battery_voltage"].r2 < m["soc"].r2
    assert m["fuel_rate"].r2 < 0.8
    # cycle fuel: the lagged meter integrates to the same fuel as the truth (lag moves, not loses, fuel)
    from hevval.metrics.energy import energy_stats

    truth = log.truth.run
    meas = log.to_run(20.0)
    f_true = energy_stats(truth.t, {"engine.fuel_rate": truth["engine.fuel_rate"], "vehicle.speed": truth["vehicle.speed"]})
    f_meas = energy_stats(meas.t, {"engine.fuel_rate": meas["engine.fuel_rate"], "vehicle.speed": meas["vehicle.speed"]})
    assert f_meas["fuel"] == pytest.approx(f_true["fuel"], rel=0.03)


def test_rc_battery_agrees_with_rint_on_a_short_pulse_and_not_on_a_long_one(nominal):
    p = nominal.battery
    t = np.arange(0, 200, 0.01)
    power = np.where((t > 10) & (t < 10.5), -40e3, 0.0) + np.where(t > 50, -20e3, 0.0)
    i, v, soc = simulate_rc(t, power, 0.6, p, RcBattery(r0_share=0.999, r2_share=0.0), hysteresis=False)
    # with all resistance ohmic the RC model is the R-int model
    v_rint = rint.terminal_voltage(i, soc, p)
    assert np.max(np.abs(v - v_rint)) < 0.05
    i, v, soc = simulate_rc(t, power, 0.6, p, RcBattery(), hysteresis=False)
    v_rint = rint.terminal_voltage(i, soc, p)
    late = t > 150  # a long discharge polarises the slow branch: the real voltage sags below R-int
    assert np.all(v[late] < v_rint[late] - 1.0)
    assert np.all(i * v - power > -1e-6 * np.abs(power) - 1e-6)  # delivers the asked power


def test_compliant_driveline_is_in_the_true_plant_dynamics():
    """The compliance switch runs the true plant with the compliant shaft (hevval/sim/shaft.py):
    the shaft dissipates, the balance still closes, and the flange torque differs from the rigid one."""
    from dataclasses import replace

    from hevval.emulate.truth import true_plant

    imp = Imperfections.none()
    rigid = true_plant(CYCLE, 3, imp)
    comp = true_plant(CYCLE, 3, replace(imp, compliance=True))
    assert rigid.summary.energy["shaft_damper_loss"] == 0.0 < comp.summary.energy["shaft_damper_loss"]
    assert abs(comp.summary.balance_relative) < 1e-9
    d = comp.run["amt.output_torque"] - rigid.run["amt.output_torque"]
    assert np.sqrt(np.mean(d ** 2)) > 5.0  # N m


def test_same_seed_same_bytes(tmp_path):
    from hevval.emulate.writers import write

    files = []
    for k in range(2):
        log = emulate(CYCLE, seed=5)
        d = tmp_path / str(k)
        d.mkdir()  # writers create no folders
        files.append([p.read_bytes() for name in ("b.mcap", "b.csv.gz", "b.log.gz", "b.mf4")
                      for p in write(log, d / name)])
    assert files[0] == files[1]
    other = emulate(CYCLE, seed=6)
    write(other, tmp_path / "o.mcap")
    assert (tmp_path / "o.mcap").read_bytes() != files[0][0]


def test_every_format_validates_to_the_same_metrics(tmp_path, nominal):
    from hevval import ingest
    from hevval.emulate.writers import write

    log = emulate(CYCLE, seed=3)
    write(log, tmp_path / "b.mcap")
    write(log, tmp_path / "b.csv.gz")
    write(log, tmp_path / "b.log.gz")
    write(log, tmp_path / "b.mf4")
    runs = {"mcap": ingest.read(tmp_path / "b.mcap"), "csv": ingest.read(tmp_path / "b.csv.gz"),
            "candump": ingest.read(tmp_path / "b.log.gz", mapping=tmp_path / "b.toml"),
            "mf4": ingest.read(tmp_path / "b.mf4")}
    res = {k: {c.name: c.metrics for c in validate(r, nominal).checks} for k, r in runs.items()}
    for fmt in ("csv", "candump", "mf4"):
        for check, m in res["mcap"].items():
            other = res[fmt][check]
            assert other.r2 == pytest.approx(m.r2, abs=5e-3), (fmt, check)
            assert other.slope == pytest.approx(m.slope, abs=5e-3), (fmt, check)


def test_emulate_cli_bad_input(cli, tmp_path):
    code, _, err = cli("emulate", "--cycle", "nope", "-o", tmp_path / "x.mcap")
    assert code == 2 and "nope" in err
    code, _, err = cli("emulate", "--cycle", CYCLE, "-o", tmp_path / "x.xlsx")
    assert code == 2 and "emulate writes" in err
    code, _, err = cli("emulate", "--cycle", CYCLE, "--without", "gremlins", "-o", tmp_path / "x.mcap")
    assert code == 2 and "gremlins" in err
    assert list(tmp_path.iterdir()) == []


def test_drivability_of_the_shipped_ctcbc_bench_run(sample_run):
    """Issue 4, with the true plant of issue 12: on the CTCBC bench run, after the default filter,
    acceleration within [-2, 1.5] m/s^2 at every sample (the HCU's acceleration cap) and jerk
    beyond +-1.5 m/s^3 on less than 0.5 % of the samples.  The excursions are the backlash clunks of
    the compliant driveline (hevval/sim/shaft.py), which the HCU's anti-jerk limit on the torque
    set points cannot shape: with the rigid true plant there are a tenth as many."""
    from hevval.validation.drivability_of_run import drivability_of_run
    from hevval.emulate.bench import emulate
    from hevval.emulate.truth import Imperfections

    d = drivability_of_run(sample_run)
    assert d.cutoff == 4.0 and d.rate == 20.0 and d.order == 4
    assert -2.0 < d.acceleration_stats.min and d.acceleration_stats.max < 1.5
    assert 0.0 < d.jerk_stats.share_beyond < 0.005
    rigid = drivability_of_run(emulate("ctcbc", seed=7, imperfections=Imperfections().without("compliance")).to_run(20.0))
    assert len(rigid.events) <= len(d.events) / 10, (len(rigid.events), len(d.events))


def test_cli_switches_are_the_emulators():
    from hevval.cli.emulate import EFFECTS as CLI

    assert set(CLI) == {f.name for f in fields(Imperfections) if f.type in ("bool", bool)}
