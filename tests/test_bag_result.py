"""Per-step alignment of bag topics, including a topic the recording holds none of the asked steps of."""

from __future__ import annotations

import numpy as np
import pytest

from ebrake_bringup.bag_result import NO_STATUS, _by_step, _end_of_roll


def test_rows_follow_the_asked_steps_and_the_last_message_of_a_step_wins():
    fields = {"step": np.array([3, 4, 4, 5]), "torque": np.array([[1.0, 1.0], [2.0, 2.0], [9.0, 9.0], [3.0, 3.0]])}
    rows = _by_step(fields, np.array([5, 4]))
    np.testing.assert_array_equal(rows["torque"], [[3.0, 3.0], [9.0, 9.0]])
    with pytest.raises(ValueError, match=r"bag lacks steps \[6\]"):
        _by_step(fields, np.array([6]))


def test_no_asked_step_gives_empty_rows_of_the_right_shape():
    """A killed run whose bag holds no command of a recorded step (the recorder matched the controller late) still
    gets its report: the commands align to nothing instead of failing on a float index (a CI run, 22 Dec)."""
    fields = {"step": np.array([5, 6]), "torque": np.array([[1.0, 2.0], [3.0, 4.0]])}
    rows = _by_step(fields, np.array([], dtype=np.int64))
    assert rows["torque"].shape == (0, 2) and rows["step"].shape == (0,)


def test_the_end_of_roll_is_the_latest_status_and_a_bag_without_one_still_gives_a_report():
    status = {
        "step": np.array([100, 300, 200]),
        "reason": np.array(["running", "stopped", "running"]),
        "stopping_distance": np.array([10.0, 30.0, 20.0]),
        "stopping_time": np.array([1.0, 3.0, 2.0]),
    }
    assert _end_of_roll(status) == ("stopped", 30.0, 3.0)
    # A CI run whose controller was killed mid-roll left a bag with no /sim_status: the report died on an argmax.
    reason, distance, stop_time = _end_of_roll({key: values[:0] for key, values in status.items()})
    assert reason == NO_STATUS and np.isnan(distance) and np.isnan(stop_time)
