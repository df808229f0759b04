"""The wall-clock step schedule of the simulator node: a late step restarts the schedule instead of catching up."""

from __future__ import annotations


class SkipAheadSchedule:
    """Wall-clock schedule of the steps: one period each; a late step restarts the schedule instead of catching up.

    A schedule anchored at the start (step k due at t0 + (k + 1) dt) gives the steps after a late
    one shortened periods until it has caught up; at a per-step cost near the period each of them
    is late too, so one stall shows as a run of misses and the measurements of that run go out in
    a burst. Here the late step counts once: the next period starts when the late step is checked,
    and the overrun is added to ``slip``, by which sim time then trails wall time (the policy of
    real-time loops that drop a missed cycle rather than run it late).

    Parameters
    ----------
    period : float
        Step period dt, wall s (> 0).
    start : float
        Wall time at which step 0's period begins, s (``time.monotonic``).
    """

    def __init__(self, period: float, start: float) -> None:
        if not period > 0.0:
            raise ValueError(f"period must be > 0 s, got {period!r}")
        self.period = period
        self.deadline = start + period
        """End of the current step's period, wall s."""
        self.misses = 0
        """Steps whose work was not done by the end of their period."""
        self.slip = 0.0
        """Sum of the overruns, wall s: how far sim time trails wall time."""
        self.last_overrun = 0.0
        """Overrun of the latest late step, wall s."""

    def wait(self, now: float) -> float:
        """Wall seconds left in the current period at ``now`` (0 and one miss counted if it is over)."""
        left = self.deadline - now
        if left >= 0.0:
            return left
        self.misses += 1
        self.last_overrun = -left
        self.slip -= left
        self.deadline = now
        return 0.0

    def advance(self) -> None:
        """Start the next step's period where the current one ends."""
        self.deadline += self.period
