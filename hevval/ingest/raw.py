"""What a format reader returns before the mapping is applied."""

from __future__ import annotations

from dataclasses import dataclass, field

from hevval.run import Signal


@dataclass
class RawLog:
    """Signals under their *source* names, with timestamps in seconds from a
    log-wide origin; ``start_time`` is the POSIX time of that origin if known."""

    signals: dict[str, Signal]
    start_time: float | None = None
    format: str = ""
    extra: dict = field(default_factory=dict)
