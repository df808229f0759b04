"""Dataset generator of the optimal-slip MLP against independent truth (closed forms, the paper's counts)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ebrake_common.friction import ROADS, Burckhardt
from ebrake_estimator import curve_family, dataset
from ebrake_estimator.curve_family import PATH_KNOTS, path_curve
from ebrake_estimator.dataset import DATASET_CONFIGS, DatasetConfig, build_split, curve_splits, road_windows

SMALL = DatasetConfig(name="small", n_train=4, n_val=1, n_test=1, points=200, seed=3)


def burckhardt_mu(b1: float, b2: float, b3: float, lam: np.ndarray) -> np.ndarray:
    return b1 * (1.0 - np.exp(-b2 * lam)) - b3 * lam


def peak_slip(b1: float, b2: float, b3: float) -> float:
    return math.log(b1 * b2 / b3) / b2


def test_paper_configuration_has_the_papers_size() -> None:
    paper = DATASET_CONFIGS["paper"]
    assert paper.split_size("train") == 24 * 2 * 9_986 == 479_328
    train = build_split(paper, "train")
    assert train.x.shape == (479_328, 30)
    assert train.x.dtype == np.float32
    assert train.target.shape == train.curve_id.shape == train.noisy.shape == train.slip.shape == (479_328,)
    assert abs(len(train) - 479_320) < 10


@pytest.mark.parametrize("split", ["train", "val", "test"])
def test_split_size_formula(split: str) -> None:
    ws = build_split(SMALL, split)
    curves = {"train": 4, "val": 1, "test": 1}[split]
    assert len(ws) == curves * 2 * (200 - 15 + 1) == SMALL.split_size(split)
    assert ws.x.shape == (len(ws), 2 * 15)
    assert int(ws.noisy.sum()) == len(ws) // 2


def test_windows_are_shuffled_copies_of_consecutive_grid_points() -> None:
    ws = build_split(SMALL, "train")
    grid = np.linspace(0.0, 1.0, SMALL.points)
    clean = ws.select(~ws.noisy)
    per_curve = SMALL.points - SMALL.window + 1
    curves = dict(curve_splits(SMALL)["train"])
    unsorted = 0
    for row in range(len(clean)):
        lam, mu = clean.x[row, 0::2].astype(float), clean.x[row, 1::2].astype(float)
        start = row % per_curve
        np.testing.assert_allclose(np.sort(lam), grid[start : start + SMALL.window], atol=1e-7)
        curve = curves[int(clean.curve_id[row])]
        # Pairs stay pairs: each mu is the curve's value at its own lambda.
        np.testing.assert_allclose(mu, burckhardt_mu(curve.b1, curve.b2, curve.b3, lam), atol=2e-6)
        unsorted += bool(np.any(np.diff(lam) < 0))
    assert unsorted > 0.99 * len(clean)


def test_noisy_copy_has_the_stated_noise_shared_by_overlapping_windows() -> None:
    config = DatasetConfig(name="noise", n_train=2, n_val=1, n_test=1, points=2_000, noise_mu=0.02, seed=5)
    ws = build_split(config, "train")
    curves = dict(curve_splits(config)["train"])
    noisy = ws.select(ws.noisy & (ws.curve_id == min(curves)))
    curve = curves[min(curves)]
    lam, mu = noisy.x[:, 0::2].astype(float), noisy.x[:, 1::2].astype(float)
    residual = mu - burckhardt_mu(curve.b1, curve.b2, curve.b3, lam)
    # Window k and k + 1 share n - 1 grid points; each point carries one noise draw.
    first = dict(zip(np.round(lam[0], 6), residual[0], strict=True))
    second = dict(zip(np.round(lam[1], 6), residual[1], strict=True))
    for key in set(first) & set(second):
        assert first[key] == pytest.approx(second[key], abs=1e-6)
    per_point = residual[np.arange(len(noisy)), np.argmin(lam, axis=1)]
    assert np.std(per_point) == pytest.approx(0.02, rel=0.08)
    assert abs(np.mean(per_point)) < 0.003


def test_targets_are_the_closed_form_optimal_slip() -> None:
    for split, curves in curve_splits(SMALL).items():
        ws = build_split(SMALL, split)
        for curve_id, curve in curves:
            expected = peak_slip(curve.b1, curve.b2, curve.b3)
            np.testing.assert_allclose(ws.target[ws.curve_id == curve_id], expected, rtol=1e-6)


def test_curves_span_the_requested_optimal_slips_evenly() -> None:
    paper = DATASET_CONFIGS["paper"]
    stars = sorted(peak_slip(c.b1, c.b2, c.b3) for curves in curve_splits(paper).values() for _, c in curves)
    np.testing.assert_allclose(stars, np.linspace(0.05, 0.17, 44), atol=1e-9)
    splits = curve_splits(paper)
    assert [len(splits[s]) for s in ("train", "val", "test")] == [24, 10, 10]
    train_ids = sorted(i for i, _ in splits["train"])
    # Both ends are training curves and no two held-out curves are neighbours: each is an interpolation.
    assert train_ids[0] == 0 and train_ids[-1] == 43
    held = sorted(i for s in ("val", "test") for i, _ in splits[s])
    assert np.all(np.diff(held) >= 2)


def test_path_passes_through_the_reference_roads() -> None:
    for position, name in ((1.0, "snow"), (2.0, "wet"), (3.0, "dry")):
        curve, ref = path_curve(position), ROADS[name]
        assert (curve.b1, curve.b2, curve.b3) == pytest.approx((ref.b1, ref.b2, ref.b3), rel=1e-12)
    stars = [path_curve(p).optimal_slip for p in np.linspace(0.0, len(PATH_KNOTS) - 1, 200)]
    assert np.all(np.diff(stars) > 0)


def test_family_is_monotone_at_every_slip_up_to_the_sticky_knot_and_holds_dry_inside() -> None:
    # Up to the sticky knot a window's friction level names one curve; just past it the curves cross, which
    # is why the braking range stops below it. Dry must be interior, or its low-slip windows are biased inward.
    slip = np.linspace(1e-4, 1.0, 2000)
    sticky = 4.0
    assert path_curve(sticky).optimal_slip == pytest.approx(0.2193, abs=1e-4)
    mu = np.array([path_curve(p).mu(slip) for p in np.linspace(0.0, sticky, 400)])
    assert np.all(np.diff(mu, axis=0) > 0)
    beyond = np.array([path_curve(p).mu(slip) for p in np.linspace(sticky, sticky + 0.3, 30)])
    assert np.any(np.diff(beyond, axis=0) < 0)
    braking = DATASET_CONFIGS["braking"]
    assert braking.lam_star_min < ROADS["snow"].optimal_slip < ROADS["dry"].optimal_slip < braking.lam_star_max
    assert braking.lam_star_max <= path_curve(sticky).optimal_slip


def test_held_out_curves_and_windows_are_disjoint_from_training() -> None:
    splits = curve_splits(SMALL)
    params = {s: {(c.b1, c.b2, c.b3) for _, c in splits[s]} for s in splits}
    ids = {s: {i for i, _ in splits[s]} for s in splits}
    for a, b in (("train", "val"), ("train", "test"), ("val", "test")):
        assert not params[a] & params[b]
        assert not ids[a] & ids[b]
    train_rows = {row.tobytes() for row in np.sort(build_split(SMALL, "train").x.reshape(-1, 15, 2), axis=1)}
    for split in ("val", "test"):
        ws = build_split(SMALL, split)
        assert set(np.unique(ws.curve_id)) == ids[split]
        held_rows = {row.tobytes() for row in np.sort(ws.x.reshape(-1, 15, 2), axis=1)}
        assert not train_rows & held_rows


def test_reproducible_by_seed() -> None:
    a, b = build_split(SMALL, "train"), build_split(SMALL, "train")
    np.testing.assert_array_equal(a.x, b.x)
    other = build_split(DatasetConfig(name="small", n_train=4, n_val=1, n_test=1, points=200, seed=4), "train")
    assert not np.array_equal(a.x, other.x)
    # Only order and noise depend on the seed: the sets of clean pairs are the same.
    np.testing.assert_array_equal(
        np.sort(a.x[~a.noisy].reshape(-1, 15, 2), axis=1), np.sort(other.x[~other.noisy].reshape(-1, 15, 2), axis=1)
    )
    assert SMALL.settings_hash() == DatasetConfig(**vars(SMALL)).settings_hash()
    assert SMALL.settings_hash() != DatasetConfig(**{**vars(SMALL), "seed": 4}).settings_hash()


def test_span_sampler_windows_stay_in_their_interval() -> None:
    config = DatasetConfig(
        name="span", sampler="span", n_train=2, n_val=1, n_test=1, windows_per_curve=500, noise_slip=0.0, seed=1
    )
    ws = build_split(config, "train")
    assert len(ws) == 2 * 2 * 500
    lam = ws.x[:, 0::2]
    width = lam.max(axis=1) - lam.min(axis=1)
    assert lam.min() >= 0.0 and lam.max() <= 1.0
    assert width.max() <= config.span_max + 1e-6
    assert np.median(ws.slip) < config.slip_max
    curves = dict(curve_splits(config)["train"])
    clean = ws.select(~ws.noisy)
    for curve_id, curve in curves.items():
        rows = clean.curve_id == curve_id
        expected = burckhardt_mu(curve.b1, curve.b2, curve.b3, clean.x[rows, 0::2].astype(float))
        np.testing.assert_allclose(clean.x[rows, 1::2], expected, atol=2e-6)


def test_reference_road_windows_target_the_published_optimal_slips() -> None:
    for name, expected in (("dry", 0.170), ("wet", 0.131), ("snow", 0.060)):
        ws = road_windows(name, SMALL)
        assert len(ws) == 2 * (SMALL.points - SMALL.window + 1)
        assert float(ws.target[0]) == pytest.approx(expected, abs=5e-4)
        assert np.all(ws.curve_id < 0)


@pytest.mark.parametrize(
    ("field", "value"),
    [("n_train", 1), ("n_val", 0), ("window", 1), ("noise_mu", -0.1), ("lam_star_max", 0.9), ("span_min", 0.0)],
)
def test_invalid_settings_name_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"DatasetConfig.{field}"):
        DatasetConfig(**{field: value})


def test_settings_hash_ignores_the_last_bits_of_derived_values(monkeypatch: pytest.MonkeyPatch) -> None:
    # Another CPU's exp/log may round the path knots differently; provenance must not change with that.
    before = SMALL.settings_hash()
    nudged = tuple(
        Burckhardt(*(float(np.nextafter(v, np.inf)) for v in (k.b1, k.b2, k.b3))) for k in curve_family.PATH_KNOTS
    )
    monkeypatch.setattr(dataset, "PATH_KNOTS", nudged)
    assert SMALL.settings_hash() == before
    # The recipe the knots are computed from does enter the hash.
    monkeypatch.setitem(curve_family.PATH_RECIPE, "past_dry", 0.9)
    assert SMALL.settings_hash() != before


def test_path_knots_pass_through_the_reference_roads_to_rounding() -> None:
    # exp(log(b)) returns b to a few ulp on any libm, so a tolerance of 1e-12 holds on every CPU.
    for knot, name in zip(curve_family.PATH_KNOTS[1:4], ("snow", "wet", "dry"), strict=True):
        road = ROADS[name]
        np.testing.assert_allclose([knot.b1, knot.b2, knot.b3], [road.b1, road.b2, road.b3], rtol=1e-12)
        assert knot.optimal_slip == pytest.approx(math.log(road.b1 * road.b2 / road.b3) / road.b2, rel=1e-12)
