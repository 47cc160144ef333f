"""Every resource limit of hevval, in one place (listed in ``docs/limits.md``).

Files from other labs can be hostile or just broken: a compressed block that
inflates to gigabytes, a log whose stamps span years, a CSV of one endless
line.  Each reader checks the sizes it is about to allocate against these
limits *before* allocating, and refuses with exit 2 naming the limit and the
environment variable that raises it.  The defaults are far above any real
bench log (the 1313 s CTCBC bench run at 20 Hz is 26 261 samples of 40
channels, 8 MB).

Every limit is read when used, so a test or a user can raise it with the
environment variable without restarting anything::

    HEVVAL_MAX_SAMPLES=1e9 hevval validate long.mcap --rate 1000
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from hevval.core.errors import HevvalInputError


@dataclass(frozen=True)
class Limit:
    name: str  # what is limited, for messages
    env: str  # environment variable that overrides the default
    default: float
    unit: str  # "samples", "bytes", "Hz", ...

    @property
    def value(self) -> float:
        raw = os.environ.get(self.env)
        if raw is None:
            return self.default
        try:
            v = float(raw)
        except ValueError:
            raise HevvalInputError(None, f"{self.env}={raw!r}: not a number") from None
        if not v > 0:
            raise HevvalInputError(None, f"{self.env}={raw!r}: must be positive")
        return v

    def how_to_raise(self) -> str:
        return f"raise it with {self.env}=N"

    def check(self, path, amount: float, what: str) -> None:
        """Refuse ``amount`` of this resource for ``what`` when it is over the limit."""
        if amount > self.value:
            raise HevvalInputError(path, f"{what}: {_fmt(amount)} {self.unit} is over the limit of "
                                         f"{_fmt(self.value)} {self.unit} for {self.name} ({self.how_to_raise()})")


def _fmt(x: float) -> str:
    if x >= 1 << 20 and float(x).is_integer():
        return f"{x:.4g}"
    return f"{x:g}"


MIB = 1 << 20
GIB = 1 << 30

#: resampling grid: span [s] x rate [Hz] + 1 (``hevval validate --max-samples`` too)
MAX_SAMPLES = Limit("the resampled time grid", "HEVVAL_MAX_SAMPLES", 1e8, "samples")
#: decoded run data (channels x grid samples x 8 bytes)
MAX_MEMORY = Limit("decoded run data", "HEVVAL_MAX_MEMORY", GIB, "bytes")
#: the common time base
MAX_RATE = Limit("the resampling rate", "HEVVAL_MAX_RATE", 10_000.0, "Hz")
#: one compressed block (MCAP chunk, MF4 DZ block, BLF container) after inflating
MAX_BLOCK = Limit("one inflated block", "HEVVAL_MAX_BLOCK", 256 * MIB, "bytes")
#: a whole compressed file (.gz input, all chunks of an MCAP, all DZ blocks) after inflating
MAX_INFLATED = Limit("an inflated file", "HEVVAL_MAX_INFLATED", GIB, "bytes")
#: one line of a text log (CSV, candump, ASC, TRC)
MAX_LINE = Limit("one text line", "HEVVAL_MAX_LINE", MIB, "bytes")
#: distinct field names of one log (MCAP JSON keys, CSV columns)
MAX_FIELDS = Limit("distinct fields of a log", "HEVVAL_MAX_FIELDS", 20_000, "fields")
#: a data file named by a mapping or vehicle file (CSV map, DBC), and a TOML file
MAX_DATA_FILE = Limit("a map, DBC or TOML file", "HEVVAL_MAX_DATA_FILE", 16 * MIB, "bytes")
#: nesting of tables and arrays in a TOML file
MAX_TOML_DEPTH = Limit("TOML nesting", "HEVVAL_MAX_TOML_DEPTH", 32, "levels")

ALL = (MAX_SAMPLES, MAX_MEMORY, MAX_RATE, MAX_BLOCK, MAX_INFLATED, MAX_LINE, MAX_FIELDS, MAX_DATA_FILE,
       MAX_TOML_DEPTH)


def check_rate(path, rate) -> float:
    """A resampling rate [Hz] that is finite, > 0 and <= :data:`MAX_RATE`."""
    try:
        r = float(rate)
    except (TypeError, ValueError):
        raise HevvalInputError(path, f"resampling rate must be a number, got {rate!r}") from None
    if not (r > 0 and r != float("inf")):
        raise HevvalInputError(path, f"resampling rate must be finite and positive, got {rate!r} Hz")
    MAX_RATE.check(path, r, "resampling rate")
    return r


def check_grid(path, span: float, rate: float, channels: int) -> int:
    """Samples of a grid of ``span`` [s] at ``rate`` [Hz]; refused before allocating when the
    grid or the ``channels`` arrays on it are over :data:`MAX_SAMPLES` / :data:`MAX_MEMORY`."""
    n = span * rate + 1
    if n > MAX_SAMPLES.value:
        raise HevvalInputError(path, f"the time grid would hold {n:.4g} samples ({span:.6g} s at {rate:g} Hz), "
                                     f"over the cap of {MAX_SAMPLES.value:.4g} samples "
                                     f"(lower --rate, trim the log, or raise {MAX_SAMPLES.env} / --max-samples)")
    need = n * 8 * (channels + 1)
    if need > MAX_MEMORY.value:
        raise HevvalInputError(path, f"{channels} channels of {n:.4g} samples ({span:.6g} s at {rate:g} Hz) "
                                     f"need {need / MIB:.0f} MiB, over the cap of {MAX_MEMORY.value / MIB:.0f} MiB "
                                     f"of run data (lower --rate or raise {MAX_MEMORY.env})")
    return int(n)
