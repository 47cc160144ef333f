"""Initial values given instead of measured: ``hevval validate --soc0 VALUE|ocv``.

A log without a SOC channel (most real logs from outside a bench) still lets
the battery_voltage check run, given the SOC at t = 0: either a number the
user knows, or ``ocv``: the SOC at which the R-int model, eq. (8),
V_b = V_oc(SOC) + R(SOC, I) I, gives the first sample's terminal voltage at
the first sample's current.  For a log that starts at rest (I = 0) that is the
inversion of the open-circuit-voltage table.  The ``soc`` check compares with
a *measured* SOC and is skipped without one, whatever is given here.

Units: SOC 0..1, voltage [V], current [A, + charging].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hevval.core.errors import HevvalInputError

OCV = "ocv"
SOC = "battery.soc"


@dataclass(frozen=True)
class InitialValue:
    """A channel's value at t = 0 that was given, not measured."""

    channel: str
    value: float
    how: str  # human-readable origin, e.g. "from the OCV table at 383.54 V, -0.06 A"

    def as_dict(self) -> dict:
        return {"channel": self.channel, "value": self.value, "how": self.how}


def parse_soc0(text: str | float | None) -> float | str | None:
    """``--soc0``: None, ``"ocv"`` or a SOC in [0, 1] (also accepted: a
    percentage written ``82%``).  Anything else is a :class:`HevvalInputError`."""
    if text is None or isinstance(text, float):
        value = text
    elif text.strip().lower() == OCV:
        return OCV
    else:
        s = text.strip()
        try:
            value = float(s[:-1]) / 100.0 if s.endswith("%") else float(s)
        except ValueError:
            raise HevvalInputError(None, f"--soc0: expected a SOC in [0, 1] or 'ocv', got {text!r}") from None
    if value is not None and not 0.0 <= value <= 1.0:
        raise HevvalInputError(None, f"--soc0: SOC {value:g} outside [0, 1]")
    return value


def soc_from_voltage(voltage: float, current: float, battery, path=None) -> float:
    """The SOC at which eq. (8) gives terminal ``voltage`` [V] at ``current`` [A, + charging].

    V_oc and R are linear in SOC between the table's knots, so V_b(SOC) at a
    fixed current is too, and the inversion between knots is exact.  The
    terminal voltage must rise strictly with SOC over the table and the
    voltage must lie within it; otherwise a :class:`HevvalInputError` naming
    ``path`` (the vehicle file).
    """
    from hevval.models.battery import terminal_voltage

    g = terminal_voltage(np.full(battery.soc.shape, float(current)), battery.soc, battery)
    if np.any(np.diff(g) <= 0):
        raise HevvalInputError(path, "[battery] the OCV table does not rise strictly with SOC: "
                                     "--soc0 ocv cannot invert it (give --soc0 VALUE)")
    if not g[0] <= voltage <= g[-1]:
        raise HevvalInputError(path, f"--soc0 ocv: the first voltage {voltage:.6g} V at {current:.3g} A is outside "
                                     f"the battery table's {g[0]:.6g}..{g[-1]:.6g} V")
    return float(np.interp(voltage, g, battery.soc))


def resolve_soc0(spec: float | str | None, run, vehicle) -> InitialValue | None:
    """The initial SOC ``spec`` (a number, ``"ocv"`` or None) stands for on ``run``.

    None when nothing is given, or when ``ocv`` cannot be applied because the
    vehicle has no ``[battery]`` or the run lacks battery.voltage/current: the
    checks that would use it are then skipped for that reason anyway.
    """
    if spec is None:
        return None
    if spec != OCV:
        return InitialValue(SOC, float(spec), "given (--soc0)")
    if vehicle.battery is None or run.missing(("battery.voltage", "battery.current")):
        return None
    v0, i0 = float(run["battery.voltage"][0]), float(run["battery.current"][0])
    soc = soc_from_voltage(v0, i0, vehicle.battery, vehicle.path)
    how = f"from the OCV table, eq. (8), at the first sample {v0:.6g} V, {i0:.3g} A"
    trained = identified_soc_range(vehicle)
    if trained is not None and not trained[0] - FAR <= soc <= trained[1] + FAR:
        import sys

        from hevval.core.errors import escape

        print(f"warning: {escape(str(vehicle.path))}: --soc0 ocv puts the initial SOC at {soc:.3f}, far outside the "
              f"SOC range {trained[0]:.3f}..{trained[1]:.3f} the battery was identified on: the OCV table is "
              "extrapolated there, and the check's score says more about that than about the model", file=sys.stderr)
        how += f" (outside the identified SOC range {trained[0]:.3f}..{trained[1]:.3f})"
    return InitialValue(SOC, soc, how)


#: how far [SOC] outside the identified range an initial SOC may lie before it is worth a warning:
#: one OCV knot step of ``hevval identify battery`` (hevval.identify.battery.OCV_STEP)
FAR = 0.05


def identified_soc_range(vehicle) -> tuple[float, float] | None:
    """The SOC range the vehicle's OCV table was identified on (its measured knots, from
    ``[provenance.battery]`` written by ``hevval identify battery``), or None when the file
    does not say (a hand-made table)."""
    prov = ((vehicle.raw or {}).get("provenance") or {}).get("battery") or {}
    at = [p.get("at") for p in prov.get("parameters", []) if isinstance(p, dict)
          and str(p.get("name", "")).startswith("ocv@") and p.get("measured", True) and p.get("at") is not None]
    at = [float(a) for a in at if isinstance(a, (int, float))]
    return (min(at), max(at)) if at else None
