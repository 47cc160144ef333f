"""Train and test figures of an identified vehicle: the matching check of
``hevval validate`` run on every run, so the table is what a separate
``hevval validate RUN --vehicle OUT --checks CHECK --soc0 ocv`` prints."""

from __future__ import annotations

from dataclasses import dataclass

#: the validate check that scores each identifier's result (a battery-electric road load without
#: torque channels is scored from battery power instead: :func:`battery_power_row`)
CHECK_OF = {"battery": "battery_voltage", "roadload": "vehicle_speed", "fuel_meter": "fuel_rate"}
BATTERY_POWER = "battery_power"  # the score's name in the table: not a validate check (Table 2 has none)


@dataclass(frozen=True)
class Row:
    run: str
    role: str  # "train" or "test"
    check: str
    status: str
    n: int
    a: float
    b: float
    r2: float
    sdfe: float
    rmse: float
    unit: str
    reason: str = ""

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def given_initial(check, run, vehicle) -> dict:
    """Initial values a run without the measured channel gets, as ``validate --soc0 ocv`` does."""
    if "battery.soc" in check.initial and "battery.soc" not in run:
        from hevval.validation.initial import OCV, resolve_soc0

        iv = resolve_soc0(OCV, run, vehicle)
        return {} if iv is None else {iv.channel: iv.value}
    return {}


def score(kind: str, vehicle_dir, runs: list[tuple[str, object, str]]) -> list[Row]:
    """One row per (name, Run, role) with the check's fit metrics (Table 3) on ``vehicle_dir``."""
    import math

    from hevval.validation.checks import BY_NAME
    from hevval.models.params import load_vehicle
    from hevval.validation.pipeline import run_check

    vehicle = load_vehicle(vehicle_dir)
    check = BY_NAME[CHECK_OF[kind]]
    rows = []
    from hevval.core.errors import HevvalInputError

    nan = math.nan
    drive = None
    if kind == "roadload":
        from hevval.identify.roadload import electric_drive_of

        drive = electric_drive_of(vehicle)
    for name, run, role in runs:
        if drive is not None and "amt.output_torque" not in run:  # a BEV without torque: from battery power
            rows.append(battery_power_row(name, run, role, drive))
            continue
        try:
            given = given_initial(check, run, vehicle)
        except HevvalInputError as e:  # e.g. a first voltage outside the identified table
            rows.append(Row(name, role, check.name, "skipped", 0, nan, nan, nan, nan, nan, "",
                            " ".join(str(e).split())))
            continue
        res = run_check(check, run, vehicle, given) if given else run_check(check, run, vehicle)
        m = res.metrics
        rows.append(Row(name, role, check.name, res.status, 0 if m is None else m.n,
                        nan if m is None else m.slope, nan if m is None else m.offset,
                        nan if m is None else m.r2, nan if m is None else m.sdfe,
                        nan if m is None else m.rmse, res.unit, res.reason or ""))
    return rows


def battery_power_row(name: str, run, role: str, drive: dict) -> Row:
    """The road-load score of a battery-electric run without torque channels: the battery
    power the identified road load and drive need for the measured speed against the measured
    battery power (:func:`hevval.identify.roadload.battery_power_model`), Table-3 metrics [W]."""
    import math

    import numpy as np

    from hevval.identify.roadload import battery_power_model
    from hevval.metrics.fit import fit_metrics

    missing = run.missing(("vehicle.speed", "battery.voltage", "battery.current"))
    if missing:
        return Row(name, role, BATTERY_POWER, "skipped", 0, *(math.nan,) * 5, "", "missing channel(s): "
                   + ", ".join(missing))
    measured, model, mask = battery_power_model(run, drive, drive["mass"])
    m = fit_metrics(np.where(mask, measured, np.nan), np.where(mask, model, np.nan), dt=1.0 / run.rate)
    return Row(name, role, BATTERY_POWER, "ok", m.n, m.slope, m.offset, m.r2, m.sdfe, m.rmse, "W", m.reason or "")
