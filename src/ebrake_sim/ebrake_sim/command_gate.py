"""Which /brake_command the simulator applies: the paired controller's, for the plant's step, with a torque in range."""

from __future__ import annotations

import math
from typing import NamedTuple

EARLY_STEPS = 10
"""Lockstep: a command this many steps ahead of the plant at most is kept until the plant gets there."""


class Rejection(NamedTuple):
    """Why a command was not applied, for the node's input guard.

    Attributes
    ----------
    field : str
        The message field at fault (``session``, ``step``, ``torque[i]``).
    value : float
        Its value.
    why : str
        The reason, in words.
    step : int
        The plant step the rejection is logged at.
    """

    field: str
    value: float
    why: str
    step: int


class CommandGate:
    """The command that answers each plant step, and the counts of those that did not.

    A command from another sender than the paired controller (``session``) is ignored first, so
    it cannot take the step from the real one. In lockstep a command for a step at most
    ``EARLY_STEPS`` ahead of the plant (the controller answered measurements forged for a future
    step) is kept and applied when the plant reaches that step; any other command for a step that
    is not the plant's (lockstep) or not newer than the last applied and not ahead of the plant
    (wall clock) is stale. A fresh command whose torque is NaN, infinite, negative or above
    ``max_torque`` is rejected and the last valid command stays applied.

    Parameters
    ----------
    session : int
        Sender id of the paired controller.
    lockstep : bool
        Lockstep (one command per step) or wall clock (the newest command for a step <= the plant's).
    max_torque : float
        Actuator limit, N m.
    initial : tuple of float
        The command applied before any came (left, right), N m.
    """

    def __init__(self, session: int, lockstep: bool, max_torque: float, initial: tuple[float, float]) -> None:
        self.session, self.lockstep, self.max_torque = session, lockstep, max_torque
        self.valid = initial
        """The command applied to the plant (left, right), N m."""
        self.answered = False
        """Whether a command answered the current step (lockstep: reset by :meth:`start_step`)."""
        self.newest_step = -1
        self.rejected = 0
        """Fresh commands with a torque out of range."""
        self.stale = 0
        """Commands for another step than the plant's (or, in wall clock, an older one)."""
        self.foreign = 0
        """Commands from another sender than the paired controller."""
        self.early_applied = 0
        """Lockstep: commands that came before the plant reached their step, applied when it did."""
        self._early: dict[int, tuple[float, float]] = {}

    def start_step(self, step: int) -> Rejection | None:
        """Lockstep, at the start of plant step ``step``: nothing answers it yet, unless a command came early."""
        self.answered = False
        early = self._early
        if not early:
            return None
        for old in [k for k in early if k < step]:
            del early[old]
        if step not in early:
            return None
        self.early_applied += 1
        return self._apply(step, early.pop(step))

    def offer(self, plant_step: int, step: int, session: int, torque: tuple[float, float]) -> Rejection | None:
        """Take a command for ``step`` from ``session``, the plant at ``plant_step``; why it is ignored, or None."""
        if session != self.session:
            self.foreign += 1
            return Rejection("session", session, "not the paired controller's: ignored", plant_step)
        if self.lockstep and plant_step < step <= plant_step + EARLY_STEPS:
            if len(self._early) < EARLY_STEPS:
                self._early.setdefault(step, torque)
            return None
        fresh = step == plant_step if self.lockstep else self.newest_step < step <= plant_step
        if not fresh:
            self.stale += 1
            why = "in the future" if step > plant_step else "stale"
            return Rejection("step", step, f"{why}: the plant is at step {plant_step}, command ignored", plant_step)
        return self._apply(step, torque)

    def _apply(self, step: int, torque: tuple[float, float]) -> Rejection | None:
        """Take the command answering ``step``: the valid command from now on, or rejected (the last one held)."""
        self.newest_step = step
        self.answered = True
        for i in (0, 1):
            value = torque[i]
            if not 0.0 <= value <= self.max_torque:  # also False for NaN
                self.rejected += 1
                why = "not a finite number" if not math.isfinite(value) else f"outside [0, {self.max_torque:g}] N m"
                return Rejection(f"torque[{i}]", value, f"{why}; holding the last valid command {self.valid}", step)
        self.valid = torque
        return None
