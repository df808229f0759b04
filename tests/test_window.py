"""Sliding window of (slip, friction) pairs: order, capacity, rejection, layout."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from ebrake_estimator.window import SlipWindow


def test_window_holds_the_latest_pairs_oldest_first_interleaved() -> None:
    window = SlipWindow(4)
    reference: deque[tuple[float, float]] = deque(maxlen=4)
    rng = np.random.default_rng(0)
    for k in range(11):
        pair = (float(rng.uniform()), float(rng.uniform()))
        assert window.push(pair)
        reference.append(pair)
        expected = np.array([value for p in reference for value in p])
        np.testing.assert_array_equal(window.array(), expected)
        assert window.fill == min(k + 1, 4)
        assert window.full == (k >= 3)


def test_missing_and_nonfinite_pairs_are_counted_and_never_enter() -> None:
    window = SlipWindow(3)
    window.push((0.1, 0.5))
    for bad in (None, (math.nan, 0.2), (0.1, math.inf)):
        assert not window.push(bad)
    window.push((0.2, 0.6))
    assert window.rejected == 3
    assert window.fill == 2
    np.testing.assert_array_equal(window.array(), [0.1, 0.5, 0.2, 0.6])


def test_array_writes_into_a_given_buffer_and_clear_empties() -> None:
    window = SlipWindow(15)
    for k in range(20):
        window.push((k / 100.0, k / 10.0))
    out = np.empty(30)
    assert window.array(out) is out
    assert out[0] == 0.05 and out[-1] == 1.9
    with pytest.raises(ValueError, match="shape"):
        window.array(np.empty(10))
    window.push(None)
    window.clear()
    assert window.fill == 0 and not window.full and window.rejected == 1
    assert window.array().shape == (0,)


def test_size_is_validated() -> None:
    with pytest.raises(ValueError, match="SlipWindow.size"):
        SlipWindow(0)
