"""StepAssembly: which plant step the controller assembles, what it lacks, and which step it answers next.

The rules are docs/architecture.md's ("Lockstep protocol", "Wall-clock mode") and docs/faults.md's:
steps are answered in order, each once; a newer step's measurement ends the pending one; a step known
only from /clock is assembled without measurements; after a backlog the newest step with both
measurements is answered and the older ones are skipped and counted.
"""

from __future__ import annotations

import pytest

from ebrake_common.plant_step import StepClock
from ebrake_common.step_reach import StepReach
from ebrake_controller.estimate_check import EstimateCheck
from ebrake_controller.step_assembly import StepAssembly
from ebrake_controller.topics import ESTIMATES, SPEED, TRUTH, WHEELS
from ebrake_controller.truth_buffer import TruthBuffer

DECIMATION = 10
CLOCK = StepClock(1000.0)


class FakeClock:
    def __init__(self) -> None:
        self.now = 50.0

    def __call__(self) -> float:
        return self.now


class Graph:
    """A StepAssembly with what it reads, and a record of the steps its ``answer`` hook answered."""

    def __init__(self, lockstep: bool = True, reach: StepReach | None = None) -> None:
        self.clock = FakeClock()
        self.reach = reach or StepReach(1e9, 1_000_000, clock=self.clock)  # no bound unless a test sets one
        self.estimates = EstimateCheck(CLOCK, DECIMATION)
        self.truth = TruthBuffer(self.reach)
        self.answered: list[int] = []
        self.steps = StepAssembly(
            self.reach, CLOCK.time, DECIMATION, lockstep, self.estimates, self.truth, self._answer, clock=self.clock
        )

    def _answer(self) -> None:
        self.answered.append(self.steps.take().step)

    def measure(self, step: int, *topics: str) -> None:
        for topic in topics or (SPEED, WHEELS):
            assert self.steps.admit(topic, step) is None
            pending = self.steps.pending
            pending.have_speed |= topic == SPEED
            pending.have_wheels |= topic == WHEELS


def test_a_step_begins_with_its_first_measurement_at_the_plants_time():
    g = Graph()
    g.clock.now = 7.0
    g.measure(42, SPEED)
    pending = g.steps.pending
    assert (pending.step, pending.time, pending.created) == (42, CLOCK.time(42), 7.0)
    assert g.steps.missing(pending, "fixed") == [WHEELS]
    g.measure(42, WHEELS)
    assert g.steps.missing(pending, "fixed") == []
    assert g.steps.newest_measured == 42


@pytest.mark.parametrize("policy", ["mlp", "uncertainty_aware"])
def test_in_lockstep_an_estimate_policy_waits_for_the_latest_ticks_estimates_of_both_wheels(policy):
    g = Graph()
    g.measure(DECIMATION + 3)
    pending = g.steps.pending
    assert g.steps.missing(pending, policy) == [ESTIMATES]
    g.estimates.newest_tick[0] = DECIMATION
    assert g.steps.missing(pending, policy) == [ESTIMATES]  # the right wheel's is still missing
    g.estimates.newest_tick[1] = DECIMATION
    assert g.steps.missing(pending, policy) == []
    assert g.steps.missing(pending, "fixed") == []  # a policy without estimates never waits for them


def test_in_wall_clock_mode_no_step_waits_for_estimates():
    g = Graph(lockstep=False)
    g.measure(DECIMATION)
    assert g.steps.missing(g.steps.pending, "mlp") == []


def test_the_oracle_waits_for_the_steps_ground_truth():
    g = Graph()
    g.measure(5)
    assert g.steps.missing(g.steps.pending, "oracle") == [TRUTH]
    g.truth.offer(5, (0.1, 0.1), answered=-1)
    assert g.steps.missing(g.steps.pending, "oracle") == []


def test_taking_a_step_answers_it_and_moves_the_reach_on():
    reach = StepReach(1000.0, 1, clock=FakeClock())
    g = Graph(reach=reach)
    g.measure(3)
    assert g.steps.take().step == 3
    assert g.steps.pending is None and g.steps.answered == 3 and reach.step == 3
    assert g.steps.take() is None


@pytest.mark.parametrize(
    ("topic", "step", "reason"),
    [
        (SPEED, 5, "duplicate of step 5"),
        (SPEED, 4, "out of order: step 5 already received"),
        (WHEELS, 4, "late: step 5 already under way"),
    ],
)
def test_a_measurement_out_of_sequence_is_refused(topic, step, reason):
    g = Graph()
    g.measure(3)
    g.steps.take()
    g.measure(5, SPEED)
    assert g.steps.admit(topic, step) == reason
    assert g.steps.pending.step == 5 and g.answered == []


def test_a_measurement_of_an_answered_step_is_late():
    g = Graph()
    g.measure(3, SPEED)
    g.steps.take()
    assert g.steps.admit(WHEELS, 3) == "late: step 3 already answered"


def test_a_measurement_beyond_the_plants_reach_is_refused():
    clock = FakeClock()
    g = Graph(reach=StepReach(1000.0, 1, clock=clock))
    g.measure(3)
    g.steps.take()
    assert "in the future" in g.steps.admit(SPEED, 5)
    clock.now += 0.0015  # 1.5 ms: the plant may have passed one unanswered step
    assert g.steps.admit(SPEED, 5) is None


def test_a_newer_steps_measurement_ends_the_pending_step_which_is_answered_first():
    g = Graph()
    g.measure(7, SPEED)  # its wheel states never come
    g.measure(8, SPEED)
    assert g.answered == [7]
    assert g.steps.pending.step == 8 and g.steps.answered == 7


def test_a_misstamped_measurement_counts_as_arrived_for_the_pending_or_the_next_step_only():
    g = Graph()
    g.measure(4)
    assert g.steps.admit_misstamped(WHEELS, 4) is g.steps.pending  # the step being assembled
    g.steps.take()
    pending = g.steps.admit_misstamped(SPEED, 5)  # none pending: the next step begins
    assert pending is g.steps.pending and pending.step == 5 and not pending.have_speed
    assert g.steps.admit(SPEED, 5) == "duplicate of step 5"  # that part has arrived
    assert g.steps.admit_misstamped(WHEELS, 6) is None  # neither the pending nor the next: dropped
    g.steps.take()
    assert g.steps.admit_misstamped(WHEELS, 7) is None  # not the step after the answered one (5)


def test_a_step_announced_by_clock_is_assembled_without_measurements():
    g = Graph()
    g.measure(9)
    g.steps.take()
    assert g.steps.announce(8, 0.008) is None
    assert g.steps.tick is None  # already answered: not kept
    g.steps.announce(11, 0.011)
    g.steps.announce(10, 0.010)  # older than the newest announced: not kept
    g.clock.now = 60.0
    pending = g.steps.from_tick()
    assert (pending.step, pending.time, pending.created, pending.ticked) == (11, 0.011, 60.0, True)
    assert g.steps.missing(pending, "fixed") == [SPEED, WHEELS]
    assert g.steps.from_tick() is None  # the tick was used


def test_a_measurement_of_an_announced_step_restarts_its_wait():
    g = Graph()
    g.steps.announce(4, 0.004)
    g.steps.from_tick()
    g.clock.now = 70.0
    g.measure(4, SPEED)
    pending = g.steps.pending
    assert pending.created == 70.0 and not pending.ticked and g.answered == []


def test_a_tick_beyond_the_plants_reach_is_refused():
    clock = FakeClock()
    g = Graph(reach=StepReach(1000.0, 1, clock=clock))
    g.measure(3)
    g.steps.take()
    assert "in the future" in g.steps.announce(1000, 1.0)
    assert g.steps.tick is None


def test_a_backlog_answers_the_newest_complete_step_and_counts_the_older_ones_skipped():
    g = Graph(lockstep=False)
    # Speeds of steps 0..4, wheel states of 0..3: 3 is the newest step with both.
    first = g.steps.skip_backlog({0, 1, 2, 3, 4}, {0, 1, 2, 3}, [0, 1, 2, 3, 4, 0, 1, 2, 3])
    assert first == 3
    assert g.steps.skipped == 3  # steps 0, 1, 2


def test_a_backlog_skips_the_pending_step_too():
    g = Graph(lockstep=False)
    g.measure(1, SPEED)
    assert g.steps.skip_backlog({2, 3}, {2, 3}, [2, 3, 2, 3]) == 3
    assert g.steps.pending is None and g.steps.skipped == 2  # pending 1 and 2
    assert g.answered == []  # skipped, not answered


def test_a_batch_without_a_newer_complete_step_is_handed_on_whole():
    g = Graph(lockstep=False)
    g.measure(5, SPEED)
    assert g.steps.skip_backlog({6}, set(), [6]) == -1  # no step with both
    assert g.steps.skip_backlog(set(), {5}, [5]) == -1  # completes the pending step, not newer
    g.steps.take()
    assert g.steps.skip_backlog({4}, {4}, [4]) == -1  # already answered
    assert g.steps.skipped == 0 and g.steps.answered == 5
