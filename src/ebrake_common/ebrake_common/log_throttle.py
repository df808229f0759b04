"""Per-kind rate limit of a node's log lines, without rclpy's ``throttle_duration_sec``.

rclpy's logger resolves the caller's frame and source file on every throttled call, logged or
not, which at 1 kHz makes a late step's warning the cause of the next step's lateness (cost in
docs/sim.md, "The node"). Asking this object first costs a clock read.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

WARN_PERIOD_S = 1.0
"""Shortest wall time between two lines of one kind, s."""


class LogThrottle:
    """At most one line per kind every ``period`` wall seconds; the first line of a kind passes at once.

    Parameters
    ----------
    period : float
        Wall seconds between two lines of one kind, s, > 0.
    clock : callable
        Wall clock in seconds (``time.monotonic``).
    """

    def __init__(self, period: float = WARN_PERIOD_S, clock: Callable[[], float] = time.monotonic) -> None:
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"LogThrottle.period must be a finite number > 0 s, got {period!r}")
        self._period = period
        self._clock = clock
        self._at: dict[str, float] = {}

    def allow(self, kind: str = "") -> bool:
        """Whether a line of ``kind`` may go out now (and, if so, start its next period)."""
        now = self._clock()
        if now - self._at.get(kind, -math.inf) < self._period:
            return False
        self._at[kind] = now
        return True
