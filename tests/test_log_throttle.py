"""LogThrottle against a hand-driven clock: one line per kind per period, the first at once."""

import pytest

from ebrake_common.log_throttle import LogThrottle


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_one_line_per_kind_per_period() -> None:
    clock = FakeClock()
    throttle = LogThrottle(1.0, clock)
    assert throttle.allow("late")
    clock.now += 0.999
    assert not throttle.allow("late")
    assert throttle.allow("lost")  # another kind has its own period
    clock.now += 0.001
    assert throttle.allow("late")  # exactly one period after the last line
    assert not throttle.allow("late")


def test_a_suppressed_call_does_not_extend_the_period() -> None:
    clock = FakeClock()
    throttle = LogThrottle(1.0, clock)
    assert throttle.allow()
    for now in (100.25, 100.5, 100.75):
        clock.now = now
        assert not throttle.allow()
    clock.now = 101.0  # one period after the line that went out, not after the suppressed calls
    assert throttle.allow()


@pytest.mark.parametrize("period", [0.0, -1.0, float("nan"), float("inf")])
def test_period_must_be_positive_and_finite(period: float) -> None:
    with pytest.raises(ValueError, match="LogThrottle.period must"):
        LogThrottle(period)
