"""The in-process closed loop on the simulator core: oracle regulation, step order, determinism."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ebrake_bringup.closed_loop import run_closed_loop
from ebrake_bringup.metrics import compute_metrics
from ebrake_common.aircraft import load_aircraft
from ebrake_common.friction import road
from ebrake_controller.interfaces import MODE_REGULATING, STATUS_DEGRADED, STATUS_OK, STATUS_WARMING_UP
from ebrake_controller.parameters import load_controller_config
from ebrake_estimator.mc_dropout import McDropoutConfig, McDropoutPredictor
from ebrake_estimator.model import SlipMLP
from ebrake_estimator.pipeline import EstimatorPipeline, EstimatorSettings


def steady(result, start: float = 1.0) -> np.ndarray:
    """Rows after ``start`` s where both wheels regulate (the braking phase after the pilot's ramp)."""
    land = result.landing
    return (land.time >= start) & (result.mode == MODE_REGULATING).all(axis=1)


@pytest.mark.parametrize("surface", ["dry", "wet", "snow"])
def test_oracle_regulates_the_mean_slip_to_the_optimum_on_each_fixed_road(surface):
    result = run_closed_loop(surface, load_controller_config(policy="oracle"), seed=3)
    rows = steady(result)
    assert rows.sum() > 2000
    mean_slip = result.landing.slip[rows].mean(axis=0)
    assert mean_slip == pytest.approx([road(surface).optimal_slip] * 2, abs=3e-3)
    metrics = compute_metrics(result)
    assert metrics.braking_efficiency > 0.98  # the pilot's 0.2 s ramp is counted
    assert metrics.locked_time == 0.0
    assert metrics.setpoint_rmse == pytest.approx(0.0, abs=1e-12)


def test_fixed_policy_holds_its_setpoint():
    result = run_closed_loop("wet", load_controller_config(policy="fixed", fixed_setpoint=0.08), seed=1)
    assert result.landing.slip[steady(result)].mean() == pytest.approx(0.08, abs=3e-3)


def test_same_seed_same_run_other_seed_other_noise():
    config = load_controller_config(policy="oracle")
    a = run_closed_loop("dw", config, seed=5)
    b = run_closed_loop("dw", config, seed=5)
    c = run_closed_loop("dw", config, seed=6)
    assert a.landing.stopping_distance == b.landing.stopping_distance
    np.testing.assert_array_equal(a.landing.command, b.landing.command)
    assert not np.array_equal(a.landing.measured_speed, c.landing.measured_speed)


def untrained_pipeline(settings: EstimatorSettings) -> EstimatorPipeline:
    """A pipeline on an untrained (but fixed) network answering about 0.15: what it estimates does not matter here."""
    torch.manual_seed(0)
    model = SlipMLP()
    with torch.no_grad():
        model.head.weight.mul_(0.01)
        model.head.bias.fill_(0.15)
    predictor = McDropoutPredictor(model, McDropoutConfig(samples=settings.samples))
    return EstimatorPipeline(predictor, load_aircraft(), settings)


def test_estimate_of_tick_k_is_the_setpoint_of_step_k():
    settings = EstimatorSettings(decimation=10, samples=20, degraded_threshold=1e9)
    pipeline = untrained_pipeline(settings)
    config = load_controller_config(policy="mlp")
    result = run_closed_loop("dry", config, pipeline, seed=2)
    est = result.estimates
    assert np.all(est.step % settings.decimation == 0)
    assert np.array_equal(est.step, np.arange(0, len(result.landing) - 1, settings.decimation))
    assert est.status[0, 0] == STATUS_WARMING_UP
    assert np.all(est.stamp <= est.time[:, None])
    usable = np.isin(est.status, (STATUS_OK, STATUS_DEGRADED)) & (result.mode[est.step] == MODE_REGULATING)
    assert usable.sum() > 100
    sp = config.setpoint
    expected = np.clip(est.optimal_slip, sp.min_setpoint, sp.max_setpoint)
    np.testing.assert_allclose(result.setpoint[est.step][usable], expected[usable])
    # Between ticks the set point is the last tick's.
    np.testing.assert_allclose(result.setpoint[est.step + 5][usable], expected[usable])


def test_rerunning_the_pipeline_reseeds_it():
    pipeline = untrained_pipeline(EstimatorSettings(samples=20))
    config = load_controller_config(policy="uncertainty_aware")
    a = run_closed_loop("dry", config, pipeline, seed=4)
    b = run_closed_loop("dry", config, pipeline, seed=4)
    np.testing.assert_array_equal(a.estimates.sigma, b.estimates.sigma)
    assert a.landing.stopping_distance == b.landing.stopping_distance


def test_estimate_policies_need_an_estimator():
    with pytest.raises(ValueError, match="needs an estimator"):
        run_closed_loop("dry", load_controller_config(policy="mlp"))
