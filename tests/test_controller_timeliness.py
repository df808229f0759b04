"""InputTimeliness: an input is lost after one miss, in time again after IN_TIME_AGAIN in-time answers.

The rules are those of docs/faults.md ("Controller"): a step waits ``stall_timeout`` in strict
lockstep, ``input_wait`` while a missing input is expected, ``lost_input_wait`` when every missing
input is lost; estimates are judged at estimator ticks only, and only in lockstep.
"""

from __future__ import annotations

import pytest

from ebrake_controller.timeliness import IN_TIME_AGAIN, InputTimeliness, InputWaits
from ebrake_controller.topics import ESTIMATES, SPEED, TRUTH, WHEELS

BOUNDED = InputWaits(lockstep=True, input_wait=0.25, lost_input_wait=0.002, stall_timeout=10.0)
STRICT = InputWaits(lockstep=True, input_wait=0.0, lost_input_wait=0.002, stall_timeout=10.0)
DECIMATION = 10


def _timeliness(waits: InputWaits = BOUNDED) -> InputTimeliness:
    return InputTimeliness(waits, DECIMATION)


def test_every_input_starts_in_time():
    t = _timeliness()
    assert t.timely == {SPEED: True, WHEELS: True, ESTIMATES: True}
    assert t.all_timely and not t.measurements_lost
    assert t.timeouts == {SPEED: 0, WHEELS: 0, ESTIMATES: 0}


def test_one_miss_makes_an_input_lost_and_counts_one_timeout():
    t = _timeliness()
    assert t.update(1, [SPEED]) == [(SPEED, False)]
    assert t.timely[SPEED] is False and t.timely[WHEELS] is True
    assert not t.all_timely
    assert t.timeouts[SPEED] == 1
    assert t.update(2, [SPEED]) == []  # still lost: no second timeout
    assert t.timeouts[SPEED] == 1


def test_a_lost_input_is_in_time_again_after_in_time_again_answers_in_a_row():
    t = _timeliness()
    t.update(1, [WHEELS])
    for k in range(2, 2 + IN_TIME_AGAIN - 1):
        assert t.update(k, []) == []
        assert t.timely[WHEELS] is False
    assert t.update(2 + IN_TIME_AGAIN - 1, []) == [(WHEELS, True)]
    assert t.timely[WHEELS] is True and t.all_timely


def test_a_miss_during_recovery_starts_the_count_again():
    t = _timeliness()
    t.update(1, [SPEED])
    for k in range(2, 2 + IN_TIME_AGAIN - 1):
        t.update(k, [])
    t.update(10, [SPEED])  # missing again one answer short of recovery
    assert t.timeouts[SPEED] == 1  # it was still lost: not a new timeout
    for k in range(11, 11 + IN_TIME_AGAIN - 1):
        assert t.update(k, []) == []
    assert t.update(11 + IN_TIME_AGAIN - 1, []) == [(SPEED, True)]


def test_estimates_count_at_estimator_ticks_only():
    t = _timeliness()
    assert t.update(DECIMATION + 3, [ESTIMATES]) == []  # between ticks: a late estimate is there by the next step
    assert t.timely[ESTIMATES] is True
    assert t.update(2 * DECIMATION, [ESTIMATES]) == [(ESTIMATES, False)]
    for i in range(1, IN_TIME_AGAIN):
        t.update(2 * DECIMATION + i, [])  # steps between ticks do not count towards recovery either
        assert t.update((2 + i) * DECIMATION, []) == []
    assert t.update((2 + IN_TIME_AGAIN) * DECIMATION, []) == [(ESTIMATES, True)]


def test_wall_clock_mode_never_judges_the_estimates():
    t = InputTimeliness(InputWaits(lockstep=False, input_wait=5e-4, lost_input_wait=5e-4, stall_timeout=10.0), 10)
    assert t.update(0, [ESTIMATES]) == []
    assert t.timely[ESTIMATES] is True


def test_measurements_count_as_lost_only_when_both_topics_are():
    t = _timeliness()
    t.update(1, [SPEED])
    assert not t.measurements_lost
    t.update(2, [SPEED, WHEELS])
    assert t.measurements_lost
    for k in range(3, 3 + IN_TIME_AGAIN):
        t.update(k, [SPEED])  # the wheel states come again, the speed does not
    assert t.timely[WHEELS] and not t.measurements_lost


def test_strict_lockstep_waits_stall_timeout_whatever_is_missing_or_lost():
    t = _timeliness(STRICT)
    t.update(DECIMATION, [SPEED, WHEELS, ESTIMATES])  # every input lost
    assert t.deadline(100.0, [SPEED]) == 100.0 + STRICT.stall_timeout
    assert t.deadline(100.0, []) == 100.0 + STRICT.stall_timeout


def test_bounded_wait_is_input_wait_while_a_missing_input_is_expected():
    t = _timeliness()
    assert t.deadline(100.0, [SPEED]) == 100.0 + BOUNDED.input_wait
    t.update(1, [SPEED])
    assert t.deadline(100.0, [SPEED]) == 100.0 + BOUNDED.lost_input_wait  # every missing input is lost
    assert t.deadline(100.0, [SPEED, WHEELS]) == 100.0 + BOUNDED.input_wait  # the wheel states are expected
    assert t.deadline(100.0, [SPEED, TRUTH]) == 100.0 + BOUNDED.input_wait  # the truth is always expected


def test_the_note_names_the_inputs_not_waited_for():
    t = _timeliness()
    t.update(1, [SPEED, WHEELS])
    assert t.note() == f"not waiting for {SPEED}, {WHEELS} (missing or late)"


def test_strict_means_lockstep_with_no_input_wait():
    assert STRICT.strict and not BOUNDED.strict
    assert not InputWaits(lockstep=False, input_wait=0.0, lost_input_wait=0.0, stall_timeout=1.0).strict


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("input_wait", {"input_wait": -0.1}),
        ("lost_input_wait", {"lost_input_wait": float("nan")}),
        ("stall_timeout", {"stall_timeout": 0.0}),
    ],
)
def test_bad_waits_are_refused_naming_the_field(field, kwargs):
    values = {"lockstep": True, "input_wait": 0.0, "lost_input_wait": 0.002, "stall_timeout": 10.0, **kwargs}
    with pytest.raises(ValueError, match=f"InputWaits.{field}"):
        InputWaits(**values)
