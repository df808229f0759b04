"""The shared least-squares slope with a drift term: exact on a plane, None on collinear regressors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ebrake_common.slope_fit import slope_and_z


def _centred(u, x, y):
    u, x, y = (np.asarray(v, dtype=float) - np.mean(v) for v in (u, x, y))
    return len(u), u @ u, u @ x, x @ x, u @ y, x @ y, y @ y


def test_the_slope_of_a_plane_with_drift_and_noise_is_found_with_its_standard_error():
    rng = np.random.default_rng(0)
    u = np.linspace(0.0, 1.0, 200)
    x = 0.1 + 0.01 * np.sign(np.sin(40.0 * u)) + 0.001 * rng.standard_normal(200)
    noise = 0.002 * rng.standard_normal(200)
    y = 2.0 + 0.5 * u + 3.0 * x + noise
    g, z = slope_and_z(*_centred(u, x, y))
    # The same fit by numpy's least squares, and its textbook standard error.
    design = np.column_stack([np.ones_like(u), u, x])
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    sigma2 = np.sum((y - design @ coef) ** 2) / (len(u) - 3)
    se = math.sqrt(sigma2 * np.linalg.inv(design.T @ design)[2, 2])
    assert g == pytest.approx(coef[2], rel=1e-9) and z == pytest.approx(coef[2] / se, rel=1e-6)
    assert g == pytest.approx(3.0, abs=0.1)


def test_collinear_drift_and_regressor_give_no_fit_and_an_exact_plane_an_infinite_z():
    u = np.linspace(0.0, 1.0, 20)
    assert slope_and_z(*_centred(u, 2.0 * u, u)) is None
    x = np.sin(7.0 * u)
    g, z = slope_and_z(*_centred(u, x, 1.0 + u - 2.0 * x))
    assert g == pytest.approx(-2.0) and (z == -math.inf or abs(z) > 1e6)
