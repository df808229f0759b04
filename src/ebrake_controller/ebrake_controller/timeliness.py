"""How long the controller waits for a step's missing inputs, and which inputs it has stopped waiting for.

In strict lockstep (``input_wait`` 0) a step waits ``stall_timeout`` for every input, after which
the run fails as stalled. With a bounded wait an input missing when its step is answered is
*lost or late*: from then on a step waits for it only ``lost_input_wait``, until it has come in
time at ``IN_TIME_AGAIN`` answers in a row, so a dead sensor or estimator costs the roll the
short wait per step, not the full one (docs/nodes.md, "controller_node").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ebrake_controller.topics import ESTIMATES, SPEED, WHEELS

IN_TIME_AGAIN = 3
"""Consecutive in-time arrivals after which a lost or late input is waited for in full again."""


@dataclass(frozen=True)
class InputWaits:
    """The controller's waits for a step's inputs.

    Parameters
    ----------
    lockstep : bool
        Whether the plant waits for each step's command.
    input_wait : float
        Longest wait for an input that is expected, wall s (>= 0; 0 in lockstep: wait for every
        input until ``stall_timeout``).
    lost_input_wait : float
        Wait for an input that last did not come in time, wall s (>= 0).
    stall_timeout : float
        Strict lockstep: wait after which the run fails as stalled, wall s (> 0).
    """

    lockstep: bool
    input_wait: float
    lost_input_wait: float
    stall_timeout: float

    def __post_init__(self) -> None:
        for name in ("input_wait", "lost_input_wait"):
            value = getattr(self, name)
            if not value >= 0.0:
                raise ValueError(f"InputWaits.{name} must be >= 0 s, got {value!r}")
        if not self.stall_timeout > 0.0:
            raise ValueError(f"InputWaits.stall_timeout must be > 0 s, got {self.stall_timeout!r}")

    @property
    def strict(self) -> bool:
        """Lockstep that waits for every input (until ``stall_timeout``) and never answers without one."""
        return self.lockstep and self.input_wait == 0.0


class InputTimeliness:
    """Per input topic (the measurements and the estimates): whether it comes in time, and the wait it gets.

    Parameters
    ----------
    waits : InputWaits
        The waits.
    decimation : int
        Estimator tick spacing in plant steps: estimates count at tick steps only (a late estimate
        is there by the next step anyway), and only in lockstep (otherwise nothing waits for them).
    """

    def __init__(self, waits: InputWaits, decimation: int) -> None:
        topics = (SPEED, WHEELS, ESTIMATES)
        self.waits = waits
        self._strict = waits.strict
        self._decimation = decimation
        self.timely = dict.fromkeys(topics, True)
        """Per topic, False while it is lost or late."""
        self.timeouts = dict.fromkeys(topics, 0)
        """Per topic, how often it went from in time to lost or late."""
        self._in_time = dict.fromkeys(topics, 0)
        self.all_timely = True
        """Every topic in time: the steady state, in which :meth:`update` has nothing to do."""
        self.measurements_lost = False
        """Both measurement topics lost or late: steps come to be known from /clock alone."""

    def deadline(self, created: float, missing: Sequence[str]) -> float:
        """Wall time at which a step begun at ``created`` stops waiting for its ``missing`` inputs, s.

        ``stall_timeout`` in strict lockstep; else ``input_wait`` while a missing input is expected
        in time (so is ``/ground_truth``, not followed here), ``lost_input_wait`` when every
        missing one is lost or late.
        """
        waits = self.waits
        if self._strict:
            return created + waits.stall_timeout
        expected = any(self.timely.get(topic, True) for topic in missing)
        return created + (waits.input_wait if expected else waits.lost_input_wait)

    def update(self, step: int, missing: Sequence[str]) -> list[tuple[str, bool]]:
        """Note the inputs ``missing`` when ``step`` is answered; returns the changes, (topic, in time now).

        A topic missing at an answer is lost or late from then on (one timeout counted); a lost one
        is in time again after ``IN_TIME_AGAIN`` answers in a row without it missing.
        """
        changes = []
        skip_estimates = not (self.waits.lockstep and step % self._decimation == 0)
        for topic, timely in self.timely.items():
            if topic == ESTIMATES and skip_estimates:
                continue
            if topic in missing:
                self._in_time[topic] = 0
                if timely:
                    self.timely[topic] = False
                    self.timeouts[topic] += 1
                    changes.append((topic, False))
            elif not timely:
                self._in_time[topic] += 1
                if self._in_time[topic] >= IN_TIME_AGAIN:
                    self.timely[topic] = True
                    changes.append((topic, True))
        self.all_timely = all(self.timely.values())
        self.measurements_lost = not (self.timely[SPEED] or self.timely[WHEELS])
        return changes

    def note(self) -> str:
        """The status text naming the inputs not waited for in full."""
        late = [topic for topic, timely in self.timely.items() if not timely]
        return f"not waiting for {', '.join(late)} (missing or late)"
