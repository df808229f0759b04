"""How far ahead of the newest step it accepted a consumer can plausibly see the plant: forged steps lie beyond.

A message's step and stamp can agree and still lie: an attacker stamps a step a million ahead to
match. But the plant moves at a bounded pace: in lockstep it passes a step only after its command
came or its ``lockstep_timeout`` (>= 1 ms) ran out; in wall clock it moves one step a period. So
from the newest step a node accepted (at wall time t0), the plant can be at most
``slack + (now - t0) * steps_per_s`` steps further now; a message beyond is refused. Without
that bound one forged far-ahead message makes every real step after it "out of order" or
"late", which freezes a lockstep roll.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class StepReach:
    """The furthest plant step plausible now, from the newest accepted step and the wall time since.

    Parameters
    ----------
    steps_per_s : float
        Fastest the plant passes steps without this node, steps per wall second (> 0).
    slack : int
        Steps always allowed past the newest accepted one (>= 1).
    clock : callable
        Wall clock, s (``time.monotonic``).
    """

    def __init__(self, steps_per_s: float, slack: int, clock: Callable[[], float] = time.monotonic) -> None:
        if not steps_per_s > 0.0:
            raise ValueError(f"StepReach.steps_per_s must be > 0, got {steps_per_s!r}")
        if slack < 1:
            raise ValueError(f"StepReach.slack must be >= 1, got {slack!r}")
        self.steps_per_s = steps_per_s
        self.slack = slack
        self._clock = clock
        self.step = -1
        """Newest accepted step (-1: none yet)."""
        self._since = clock()

    def accepted(self, step: int) -> None:
        """Note that ``step`` was accepted now (a newer step moves the reference, an older one does nothing)."""
        if step > self.step:
            self.step, self._since = step, self._clock()

    def limit(self) -> int:
        """Furthest plausible step now."""
        return self.step + self.slack + int((self._clock() - self._since) * self.steps_per_s)

    def problem(self, step: int) -> str | None:
        """Why ``step`` cannot be where the plant is now, or None (always None before a step was accepted).

        Before the first accepted step nothing tells how far the roll has gone: a node started or
        restarted mid-roll must take the first step it sees, or it would stay blind for as long as
        the roll had run. A forged first message therefore wins the start-up race (docs/faults.md).
        """
        if self.step < 0:
            return None
        limit = self.limit()
        if step <= limit:
            return None
        return f"beyond step {limit}, the furthest the plant can be since step {self.step}: in the future"
