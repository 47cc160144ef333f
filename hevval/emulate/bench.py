"""``emulate``: a bench log of the true plant over a drive cycle, from a seed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hevval.emulate.sensors import STREAMS, MeasuredStream, measure
from hevval.emulate.truth import Imperfections, TruePlant, true_plant
from hevval.core.run import Signal

#: POSIX start time stamped on emulated logs (2026-01-05 09:00:00 UTC): fixed, so
#: that the same seed gives byte-identical files
START_TIME = 1767603600.0


@dataclass(frozen=True)
class BenchLog:
    """An emulated bench log: the measured streams plus the truth behind them."""

    cycle: str
    seed: int
    streams: list[MeasuredStream]
    truth: TruePlant
    imperfections: Imperfections
    start_time: float = START_TIME

    def signals(self) -> dict[str, Signal]:
        """Every measured channel with its own stamps (for :meth:`hevval.core.run.Run.from_signals`)."""
        return {ch: Signal(ms.stamps, v) for ms in self.streams for ch, v in ms.values.items()}

    def to_run(self, rate: float = 20.0):
        from hevval.core.run import Run, RunMeta

        meta = RunMeta(source=None, start_time=self.start_time,
                       extra={"format": "emulated bench", "cycle": self.cycle, "seed": self.seed})
        return Run.from_signals(self.signals(), rate=rate, meta=meta)

    def metadata(self) -> dict[str, str]:
        f = self.truth.factors
        return {"generator": "hevval emulate", "cycle": self.cycle, "seed": str(self.seed),
                "mu_star": f"{self.truth.mu_star:.6g}",
                **{f"factor.{k}": f"{v:.6g}" for k, v in sorted(f.items())}}


def emulate(cycle, seed: int = 7, imperfections: Imperfections = Imperfections(), vehicle=None,
            soc0: float = 0.6, dt: float = 0.01, streams=STREAMS) -> BenchLog:
    """Run the true plant over ``cycle`` and measure it through the bench's chains.

    Deterministic in ``seed``: parameter draws and measurement noise come from
    separate generators seeded from it, so switching one effect off leaves the
    draws of the others unchanged.
    """
    truth = true_plant(cycle, seed, imperfections, vehicle=vehicle, soc0=soc0, dt=dt)
    rng = np.random.default_rng([seed, 1])
    measured = measure(truth.run, rng, imperfections, streams)
    name = cycle if isinstance(cycle, str) else getattr(cycle, "name", "cycle")
    return BenchLog(cycle=str(name), seed=seed, streams=measured, truth=truth, imperfections=imperfections)
