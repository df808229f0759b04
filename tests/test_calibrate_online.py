"""scripts/calibrate_online.py: the windows it fits on are the estimator's own online estimates, with the truth."""

import numpy as np
from calibrate_online import roll_windows

from ebrake_common.aircraft import load_aircraft
from ebrake_common.friction import ROADS
from ebrake_estimator.estimator_artifact import DEFAULT_ESTIMATOR, load_estimator_artifact
from ebrake_estimator.pipeline import EstimatorPipeline, EstimatorSettings, load_predictor
from ebrake_sim.landing import LandingConfig, simulate_landing
from ebrake_sim.sinusoid_brake import SinusoidBrake


def test_open_loop_windows_are_the_pipelines_formed_estimates_with_the_surfaces_optimal_slip() -> None:
    artifact = load_estimator_artifact(DEFAULT_ESTIMATOR)
    got = roll_windows(artifact, "Wet", 3, "open", max_time=1.5).arrays()
    # The same roll with the plain pipeline, as the estimator node runs it: the recording must not change it.
    pipeline = EstimatorPipeline(load_predictor(DEFAULT_ESTIMATOR), load_aircraft(), EstimatorSettings())
    pipeline.reset(3)
    brake, formed = SinusoidBrake(), []

    def law(m):
        formed.extend((e.optimal_slip, e.sigma) for e in pipeline.update(m) if e.status in (1, 2))  # OK, DEGRADED
        return (brake.torque(m.time),) * 2

    simulate_landing("Wet", None, law, LandingConfig(max_time=1.5), seed=3)
    assert len(formed) > 100
    mean, sigma = np.array(formed).T
    np.testing.assert_array_equal(got["mean"], mean)
    # Each window's MC variance and slip give back that estimate's sigma: the records are aligned with the ticks.
    np.testing.assert_allclose(artifact.calibration.std(got["mc_variance"], got["slip"]), sigma, rtol=1e-12)
    np.testing.assert_allclose(got["truth"], ROADS["wet"].optimal_slip, rtol=1e-12)
    assert (got["mc_variance"] > 0).all() and ((got["slip"] > 0) & (got["slip"] < 1)).all()


def test_sparse_slip_bands_merge_into_their_neighbours() -> None:
    from calibrate_online import populated_edges

    slip = np.concatenate([np.full(5, 0.005), np.full(50, 0.03), np.full(50, 0.1), np.full(3, 0.5)])
    # Bands of (0.01, 0.02, 0.08, 0.3): 5, 0, 50, 50, 3 windows; with 20 needed the ends and the empty one merge.
    assert populated_edges(slip, (0.01, 0.02, 0.08, 0.3), 20) == (0.08,)
    assert populated_edges(slip, (0.01, 0.02, 0.08, 0.3), 1) == (0.02, 0.08, 0.3)  # [0.01, 0.02) joins [0, 0.01)
    assert populated_edges(slip, (0.08,), 200) == ()
