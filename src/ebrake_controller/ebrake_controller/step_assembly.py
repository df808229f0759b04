"""The plant step the controller is assembling from its inputs, and which step comes next.

Steps are answered in order, each once. A step begins with its first accepted measurement (or,
while both measurement topics are lost, with the simulator's /clock tick of it); a measurement
of a newer step ends the pending one, which is then answered with what it has. What a step
still lacks is :meth:`StepAssembly.missing`; in wall-clock mode a batch that holds several steps
skips to the newest step with both measurements (:meth:`StepAssembly.skip_backlog`). The
protocol: docs/architecture.md, "Lockstep protocol" and "Wall-clock mode".
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Set
from dataclasses import dataclass

from ebrake_common.plant_step import step_problem
from ebrake_common.step_reach import StepReach
from ebrake_controller.estimate_check import EstimateCheck
from ebrake_controller.setpoint import ESTIMATE_POLICIES
from ebrake_controller.topics import ESTIMATES, MEASUREMENTS, SPEED, TRUTH, WHEELS
from ebrake_controller.truth_buffer import TruthBuffer


@dataclass
class PendingStep:
    """The plant step being assembled: its measurements as they came (NaN: none or rejected).

    Attributes
    ----------
    step : int
        Plant step k.
    time : float
        Its sim time, s.
    created : float
        Wall time from which its missing inputs are waited for, s.
    speed : float
        Measured ground speed, m/s.
    rates : (float, float)
        Measured wheel angular rates, rad/s.
    torques : (float, float)
        Measured applied brake torques, N m.
    have_speed, have_wheels : bool
        Whether the /ground_speed and /wheel_states part has arrived (usable or not).
    ticked : bool
        Announced by /clock, no measurement yet: the wait restarts at the first measurement.
    """

    step: int
    time: float
    created: float
    speed: float = math.nan
    rates: tuple[float, float] = (math.nan, math.nan)
    torques: tuple[float, float] = (math.nan, math.nan)
    have_speed: bool = False
    have_wheels: bool = False
    ticked: bool = False


class StepAssembly:
    """The pending step, the newest answered one, and each measurement topic's newest step.

    Parameters
    ----------
    reach : StepReach
        The plant's reach since the newest answered step (:meth:`take` moves it on).
    step_time : callable
        Sim time of a plant step, s (``StepClock.time``: the plant's own k dt).
    decimation : int
        Estimator tick spacing in plant steps.
    lockstep : bool
        Whether a step waits for its estimates (never in wall-clock mode).
    estimates : EstimateCheck
        Which estimator ticks have come, per wheel.
    truth : TruthBuffer
        Oracle: which steps' ground truth has come.
    answer : callable
        Answers the pending step with what it has (through :meth:`take`); called when a
        measurement of a newer step ends it.
    clock : callable
        Wall clock, s.
    """

    def __init__(
        self,
        reach: StepReach,
        step_time: Callable[[int], float],
        decimation: int,
        lockstep: bool,
        estimates: EstimateCheck,
        truth: TruthBuffer,
        answer: Callable[[], None],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.reach = reach
        self._step_time = step_time
        self._decimation = decimation
        self._lockstep = lockstep
        self._estimates = estimates
        self._truth = truth
        self._answer = answer
        self._clock = clock
        self.pending: PendingStep | None = None
        self.answered = -1
        """Newest step answered (-1: none)."""
        self.last_step = dict.fromkeys(MEASUREMENTS, -1)
        """Per measurement topic, the newest step accepted on it."""
        self.tick: tuple[int, float] | None = None
        """Newest step /clock announced and not yet answered, with its sim time, s."""
        self.skipped = 0
        """Wall-clock mode: steps skipped unanswered behind a backlog."""

    @property
    def newest_measured(self) -> int:
        """Newest step of an accepted measurement (-1: none)."""
        return max(self.last_step.values())

    def admit(self, topic: str, step: int) -> str | None:
        """A measurement of ``step`` on ``topic`` (stamped right): None once it is :attr:`pending`, else why not.

        A step beyond the plant's reach, out of sequence on its topic, already answered or older
        than the pending step is refused; a newer step than the pending one ends that one.
        """
        why = self.reach.problem(step) or step_problem(step, self.last_step[topic], self.answered)
        pending = self.pending
        if why is None and pending is not None and step < pending.step:
            why = f"late: step {pending.step} already under way"
        if why is None:
            self.last_step[topic] = step
            self._begin(step)
        return why

    def admit_misstamped(self, topic: str, step: int) -> PendingStep | None:
        """A measurement of ``step`` whose stamp is wrong: the step for which it counts as arrived, or None.

        Its values are not used, but the pending step (or the next one, when none is pending) need
        not wait for it.
        """
        pending = self.pending
        if pending is not None and pending.step == step:
            return pending
        if pending is None and step == self.answered + 1 and step > self.last_step[topic]:
            self.last_step[topic] = step
            return self._begin(step)
        return None

    def _begin(self, step: int) -> PendingStep:
        pending = self.pending
        if pending is not None and pending.step != step:
            self._answer()
            pending = None
        if pending is None:
            pending = self.pending = PendingStep(step, self._step_time(step), self._clock())
        elif pending.ticked:
            # The clock only said the step exists; what is still missing is waited for from its first measurement.
            pending.ticked = False
            pending.created = self._clock()
        return pending

    def announce(self, step: int, sim_time: float) -> str | None:
        """/clock says the plant is at ``step`` (sim time ``sim_time``, s): None, else why it cannot be.

        A step within the plant's reach is kept if it is newer than the answered one and than
        the newest kept.
        """
        if (why := self.reach.problem(step)) is not None:
            return why
        if step > self.answered and (self.tick is None or step > self.tick[0]):
            self.tick = (step, sim_time)
        return None

    def from_tick(self) -> PendingStep | None:
        """Begin the newest announced step not yet answered, with no measurement yet; None if there is none.

        Only for when nothing is pending: it replaces :attr:`pending`.
        """
        tick, self.tick = self.tick, None
        if tick is None or tick[0] <= self.answered:
            return None
        self.pending = PendingStep(tick[0], tick[1], self._clock(), ticked=True)
        return self.pending

    def missing(self, pending: PendingStep, policy: str) -> list[str]:
        """The inputs ``pending`` still lacks under set-point policy ``policy``, as topic names.

        Both measurements; in lockstep, for a policy that uses estimates, those of the latest
        estimator tick <= the step from both wheels; for ``oracle``, the step's ground truth.
        """
        missing = []
        if not pending.have_speed:
            missing.append(SPEED)
        if not pending.have_wheels:
            missing.append(WHEELS)
        if self._lockstep and policy in ESTIMATE_POLICIES:
            tick = pending.step - pending.step % self._decimation
            if min(self._estimates.newest_tick) < tick:
                missing.append(ESTIMATES)
        if policy == "oracle" and pending.step not in self._truth:
            missing.append(TRUTH)
        return missing

    def take(self) -> PendingStep | None:
        """The pending step, now answered (None if none is pending)."""
        pending, self.pending = self.pending, None
        if pending is not None:
            self.answered = pending.step
            self.reach.accepted(pending.step)
        return pending

    def skip_backlog(self, speed_steps: Set[int], wheel_steps: Set[int], steps: Iterable[int]) -> int:
        """Wall-clock mode: skip what a batch of measurements holds behind its newest complete step.

        The simulator applies the newest command for a step <= its own, so answering older steps
        only adds delay. If the newest step with both measurements stamped right is newer than the
        answered and the pending step, the steps before it (of the batch, and the pending one) are
        skipped unanswered and counted in :attr:`skipped`.

        Parameters
        ----------
        speed_steps, wheel_steps : set of int
            Steps of the batch's /ground_speed and /wheel_states messages stamped right.
        steps : iterable of int
            Steps of all the batch's measurements.

        Returns
        -------
        int
            The step from which the batch's measurements are to be handed on (older ones are
            dropped unchecked); -1 if the batch holds no such newer step: all are handed on.
        """
        newest = max(speed_steps & wheel_steps, default=-1)
        pending = self.pending
        if newest <= self.answered or (pending is not None and newest <= pending.step):
            return -1
        skipped = {k for k in steps if self.answered < k < newest}
        if pending is not None:
            skipped.add(pending.step)
            self.pending = None
        self.skipped += len(skipped)
        return newest
