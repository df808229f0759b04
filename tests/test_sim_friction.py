"""The paper's reference roads: lambda* and mu* from the closed form agree with a numeric argmax."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ebrake_common.friction import ROADS

# Published optimal slips (DESIGN.md / section II-A): dry 0.170, wet 0.131, snow 0.060.
PUBLISHED_OPTIMAL_SLIP = {"dry": 0.170, "wet": 0.131, "snow": 0.060}


@pytest.mark.parametrize("road", sorted(ROADS))
def test_optimal_slip_matches_closed_form_numeric_argmax_and_paper(road):
    curve = ROADS[road]
    closed = math.log(curve.b1 * curve.b2 / curve.b3) / curve.b2
    # Independent of the class: a dense grid, refined by golden-section search on mu itself.
    grid = np.linspace(0.0, 1.0, 200_001)
    mu = curve.b1 * (1.0 - np.exp(-curve.b2 * grid)) - curve.b3 * grid
    i = int(np.argmax(mu))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(80):
        a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        if curve.mu(a) > curve.mu(b):
            hi = b
        else:
            lo = a
    numeric = (lo + hi) / 2.0
    assert curve.optimal_slip == pytest.approx(closed, abs=1e-12)
    assert curve.optimal_slip == pytest.approx(numeric, abs=1e-7)
    assert round(curve.optimal_slip, 3) == PUBLISHED_OPTIMAL_SLIP[road]
    assert curve.peak_friction == pytest.approx(float(mu.max()), abs=1e-9)
    assert curve.peak_friction == pytest.approx(curve.b1 * (1 - math.exp(-curve.b2 * closed)) - curve.b3 * closed)
    assert curve.dmu_dslip(curve.optimal_slip) == pytest.approx(0.0, abs=1e-9)
