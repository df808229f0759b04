"""TruthBuffer: the oracle holds only ground truth a plant can have sent, at most ``capacity`` steps of it.

docs/faults.md, row 13: a step not yet answered, within the plant's reach, a finite slip in (0, 1) per
wheel; when full, the furthest step held gives way to a nearer one; answering a step drops it and
every older one.
"""

from __future__ import annotations

import math

import pytest

from ebrake_common.step_reach import StepReach
from ebrake_controller.truth_buffer import TRUTH_AHEAD_STEPS, TruthBuffer

SLIP = (0.17, 0.13)


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _buffer(capacity: int = TRUTH_AHEAD_STEPS) -> TruthBuffer:
    return TruthBuffer(StepReach(1000.0, 1, clock=FakeClock()), capacity)


def test_a_valid_truth_is_held_until_its_step_is_answered():
    truth = _buffer()
    assert truth.offer(5, SLIP, answered=-1) is None
    assert len(truth) == 1 and 5 in truth and truth[5] == SLIP
    assert truth.take(5) == SLIP
    assert len(truth) == 0 and truth.take(5) is None


def test_answering_a_step_drops_every_older_step_and_keeps_the_newer():
    truth = _buffer()
    for k in (3, 4, 6, 7):
        truth.offer(k, SLIP, answered=-1)
    assert truth.take(5) is None  # step 5's truth never came
    assert 3 not in truth and 4 not in truth
    assert 6 in truth and 7 in truth


def test_a_step_already_answered_is_late():
    assert _buffer().offer(10, SLIP, answered=10) == ("step", 10, "late: step 10 already answered")


def test_a_step_beyond_the_plants_reach_is_refused():
    clock = FakeClock()
    reach = StepReach(1000.0, 1, clock=clock)
    reach.accepted(10)
    truth = TruthBuffer(reach)
    assert truth.offer(11, SLIP, answered=10) is None
    field, value, why = truth.offer(12, SLIP, answered=10)
    assert (field, value) == ("step", 12) and "in the future" in why
    assert 12 not in truth


def test_a_full_buffer_refuses_a_further_step_and_lets_a_nearer_one_evict_the_furthest():
    truth = _buffer(capacity=3)
    for k in (1, 2, 4):
        assert truth.offer(k, SLIP, answered=0) is None
    assert truth.offer(5, SLIP, answered=0) == ("step", 5, "3 steps of truth already waiting: history full")
    assert truth.offer(3, SLIP, answered=0) is None  # nearer than the furthest (4): 4 goes
    assert len(truth) == 3 and 3 in truth and 4 not in truth
    assert truth.offer(2, (0.2, 0.2), answered=0) is None  # a step already held is replaced, nothing evicted
    assert truth[2] == (0.2, 0.2) and len(truth) == 3


@pytest.mark.parametrize(("slip", "wheel"), [((math.nan, 0.1), 0), ((0.1, 1.5), 1), ((0.0, 0.1), 0), ((0.1, 1.0), 1)])
def test_a_slip_outside_0_1_is_refused_naming_the_wheel(slip, wheel):
    truth = _buffer()
    field, value, why = truth.offer(1, slip, answered=0)
    assert field == f"optimal_slip[{wheel}]" and why == "not a finite slip in (0, 1)"
    assert value is slip[wheel] and 1 not in truth


def test_capacity_below_one_is_refused():
    with pytest.raises(ValueError, match="TruthBuffer.capacity"):
        _buffer(capacity=0)
