"""StepReach: the furthest plausible plant step grows with wall time from the newest accepted step."""

from __future__ import annotations

import pytest

from ebrake_common.step_reach import StepReach


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_reach_is_slack_plus_what_the_plant_can_pass_since_the_newest_step():
    clock = FakeClock()
    reach = StepReach(steps_per_s=1000.0, slack=1, clock=clock)
    reach.accepted(41)
    assert reach.problem(42) is None
    assert "in the future" in reach.problem(43)
    clock.now += 0.0105  # 10.5 ms: the plant may have passed 10 unanswered steps
    assert reach.limit() == 52
    reach.accepted(30)  # an older step moves nothing
    assert reach.limit() == 52
    reach.accepted(50)
    assert reach.limit() == 51
    assert "in the future" in reach.problem(1_000_050)


@pytest.mark.parametrize(("rate", "slack"), [(0.0, 1), (1000.0, 0)])
def test_bad_settings_are_refused(rate, slack):
    with pytest.raises(ValueError, match="StepReach"):
        StepReach(rate, slack)


def test_a_node_started_mid_roll_takes_the_first_step_it_sees():
    # Nothing bounds the roll before the first accepted step; after it, the bound holds again.
    clock = FakeClock()
    reach = StepReach(steps_per_s=1000.0, slack=1, clock=clock)
    assert reach.problem(5000) is None
    reach.accepted(5000)
    assert reach.problem(5001) is None
    assert "in the future" in reach.problem(5002)
