"""scripts/window_span.py and EstimatorPipeline.window_pairs: the span is taken over the estimate's own window."""

import numpy as np
from window_span import SpanRecorder

from ebrake_common.aircraft import load_aircraft
from ebrake_estimator.pipeline import load_predictor
from ebrake_sim.landing import LandingConfig, simulate_landing


def test_window_pairs_are_the_windows_pairs_and_the_span_their_slip_range() -> None:
    pipeline = SpanRecorder(load_predictor(), load_aircraft())
    pipeline.reset(0)
    windows: list[np.ndarray] = []

    def law(m):
        pipeline.update(m)
        if m.step % 10 == 0:  # a tick: the windows the two estimates were just formed on
            windows.extend(pipeline.window_pairs(w).copy() for w in (0, 1) if pipeline.window_fill(w) == 15)
        return (400.0 * m.time / 0.3 * 10, 400.0 * m.time / 0.3 * 10)  # a ramp through the low-slip range

    simulate_landing("Dry", None, law, LandingConfig(max_time=0.3), seed=0)
    assert windows and pipeline.spans
    last = pipeline.window_pairs(0)
    assert last.shape == (2 * pipeline.window_fill(0),) and tuple(last[-2:]) == pipeline.latest_pair(0)
    # Every full window was formed into an estimate here: the recorded spans are their slip ranges, in order.
    np.testing.assert_array_equal(pipeline.spans, [np.ptp(w[0::2]) for w in windows])
    assert max(pipeline.spans) > 0.0
