"""What a message of plant step k must carry: the step's own stamp, and a place in its topic's sequence.

Pure rules (no ROS), shared by the node shells and the controller's step logic: the simulator
stamps step k ``round(k * 1e9 / rate_hz)`` ns (:class:`StepClock`), and a topic's steps come
once each and in order (:func:`step_problem`). ``ebrake_common.ros.input_guard`` imports both
for the nodes.
"""

from __future__ import annotations

import math

STAMP_SLACK_NS = 1000
"""Tolerance of the stamp of step k around round(k * 1e9 / rate_hz), ns (the simulator's stamps are exact)."""


class StepClock:
    """Stamp of plant step k as the simulator sets it; checks that a message's step and stamp agree.

    Parameters
    ----------
    rate_hz : float
        Plant step rate, Hz (the simulator's ``rate_hz``), finite, > 0.
    """

    def __init__(self, rate_hz: float) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"parameter rate_hz must be a finite number > 0 Hz, got {rate_hz!r}")
        self.rate_hz = float(rate_hz)
        self._step_ns = 1e9 / self.rate_hz
        self._dt = 1.0 / self.rate_hz

    def stamp_ns(self, step: int) -> int:
        """Stamp of step ``step``, ns (the simulator's ``round(k * 1e9 / rate_hz)``)."""
        return round(step * self._step_ns)

    def time(self, step: int) -> float:
        """Sim time of step ``step``, s: the plant's own ``k * dt``, to the bit (a stamp's seconds may differ).

        The nodes take a measurement's time from here, not from its stamp, so that the graph computes with the
        numbers the in-process loop computes with.
        """
        return step * self._dt

    def snap(self, sec: int, nanosec: int) -> float:
        """A stamp as sim time, s: :meth:`time` of the step it is the stamp of, else its own seconds."""
        step = round((sec * 1_000_000_000 + nanosec) / self._step_ns)
        return self.time(step) if self.stamp_problem(step, sec, nanosec) is None else sec + 1e-9 * nanosec

    def stamp_problem(self, step: int, sec: int, nanosec: int) -> str | None:
        """Why a stamp (sec, nanosec) cannot belong to plant step ``step``, or None if it does."""
        got = sec * 1_000_000_000 + nanosec
        expected = round(step * self._step_ns)
        if abs(got - expected) <= STAMP_SLACK_NS:
            return None
        late = (expected - got) * 1e-9
        if late > 0.0:
            return f"{late:.6g} s behind step {step} (t = {expected * 1e-9:.6g} s at {self.rate_hz:g} Hz): stale"
        return f"{-late:.6g} s ahead of step {step} (t = {expected * 1e-9:.6g} s at {self.rate_hz:g} Hz): in the future"


def step_problem(step: int, last: int, answered: int = -1) -> str | None:
    """Why a message of ``step`` is out of sequence after ``last`` (newest accepted on its topic), or None.

    ``answered``: the newest step already answered (controller), whose inputs come too late.
    """
    if step == last:
        return f"duplicate of step {last}"
    if step < last:
        return f"out of order: step {last} already received"
    if step <= answered:
        return f"late: step {answered} already answered"
    return None
