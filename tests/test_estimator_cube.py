"""The friction-cube dataset: valid curves with the closed-form peak, holes around the table roads, provenance."""

from __future__ import annotations

from dataclasses import asdict, replace

import numpy as np
import pytest

from ebrake_common import friction
from ebrake_common.friction import Burckhardt
from ebrake_estimator.curve_family import EXCLUDED_ROADS, CubeConfig, physical_coordinates, physical_curve
from ebrake_estimator.dataset import DATASET_CONFIGS, DatasetConfig, build_split, curve_splits

CUBE = DATASET_CONFIGS["cube"]
SMALL = replace(CUBE, n_train=300, n_val=50, n_test=50, windows_per_curve=20)


def all_curves(config: DatasetConfig) -> list[Burckhardt]:
    return [curve for split in curve_splits(config).values() for _, curve in split]


def test_physical_curve_has_the_requested_peak_and_shape() -> None:
    for mu_star, lam_star, shape in ((1.17, 0.17, 4.08), (0.19, 0.06, 5.65), (1.0, 0.40, 2.58)):
        curve = physical_curve(mu_star, lam_star, shape)
        lam = np.linspace(0.0, 1.0, 200_001)
        # The numeric argmax of mu on a fine grid, independent of the closed form.
        assert lam[np.argmax(curve.mu(lam))] == pytest.approx(lam_star, abs=1e-5)
        assert float(np.max(curve.mu(lam))) == pytest.approx(mu_star, rel=1e-9)
        assert physical_coordinates(curve) == pytest.approx((mu_star, lam_star, shape), rel=1e-12)


def test_every_kept_curve_has_an_interior_peak_at_its_closed_form_slip() -> None:
    cube = CUBE.cube
    lam = np.linspace(0.0, 1.0, 20_001)
    curves = all_curves(SMALL)
    assert len(curves) == 400
    for curve in curves:
        mu = np.asarray(curve.mu(lam))
        peak = int(np.argmax(mu))
        assert 0 < peak < lam.size - 1, curve
        assert lam[peak] == pytest.approx(curve.optimal_slip, abs=1e-4)
        mu_star, lam_star, shape = physical_coordinates(curve)
        assert cube.peak_friction_min <= mu_star <= cube.peak_friction_max
        assert cube.optimal_slip_min <= lam_star <= cube.optimal_slip_max
        assert cube.shape_min <= shape <= cube.shape_max
        assert mu[-1] >= cube.locked_ratio_min * mu_star


def test_cube_covers_the_table_roads_and_more() -> None:
    coords = np.array([physical_coordinates(c) for c in all_curves(CUBE)])
    for name, b1, b2, b3 in EXCLUDED_ROADS:
        road = np.array(physical_coordinates(Burckhardt(b1, b2, b3)))
        assert (coords.min(axis=0) < road).all() and (road < coords.max(axis=0)).all(), name
    lam = coords[:, 1]
    assert lam.min() < 0.05 and lam.max() > 0.45


def test_neighbourhoods_of_the_table_roads_are_excluded_from_every_split() -> None:
    cube = CUBE.cube
    coords = np.array([physical_coordinates(c) for c in all_curves(CUBE)])
    for name, curve in cube.excluded_curves().items():
        distance = cube.distance(coords, curve)
        assert distance.min() >= cube.exclusion_radius, name
        # The hole is not empty space by accident: without it, curves fall inside.
        assert distance.min() < 2.0 * cube.exclusion_radius, name
        road = np.array([physical_coordinates(curve)])
        assert not cube.valid(road)[0]
    no_holes = replace(CUBE, cube=replace(cube, excluded=()))
    open_coords = np.array([physical_coordinates(c) for c in all_curves(no_holes)])
    dry = cube.excluded_curves()["asphalt_dry"]
    assert cube.distance(open_coords, dry).min() < cube.exclusion_radius


def test_excluded_roads_are_the_standard_table() -> None:
    table = getattr(friction, "TABLE_ROADS", None)
    if table is None:
        pytest.skip("ebrake_common.friction.TABLE_ROADS not on this branch yet")
    for name, b1, b2, b3 in EXCLUDED_ROADS:
        assert asdict(table[name]) == {"b1": b1, "b2": b2, "b3": b3}
    assert set(table) - {name for name, *_ in EXCLUDED_ROADS} == {"ice"}


def test_cube_windows_are_drawn_like_the_braking_windows() -> None:
    ws = build_split(SMALL, "val")
    assert len(ws) == SMALL.split_size("val") == 50 * 2 * 20
    clean = ws.select(~ws.noisy)
    slips = clean.x[:, 0::2]
    assert slips.min() >= 0.0 and slips.max() <= SMALL.slip_max + SMALL.span_max
    width = slips.max(axis=1) - slips.min(axis=1)
    assert width.max() <= SMALL.span_max


def test_splits_are_disjoint_and_reproducible() -> None:
    a, b = curve_splits(SMALL), curve_splits(SMALL)
    assert a == b
    ids = [i for split in a.values() for i, _ in split]
    assert len(ids) == len(set(ids))
    assert curve_splits(replace(SMALL, seed=1))["train"][0][1] != a["train"][0][1]


def test_settings_hash_keeps_the_path_datasets_and_includes_the_cube() -> None:
    # Hashes of decimal settings only: fixed strings on every CPU. paper and braking keep the hash their
    # committed artifact records; a cube setting changes the hash.
    assert DATASET_CONFIGS["braking"].settings_hash().startswith("1b43409089eb")
    assert DATASET_CONFIGS["paper"].settings_hash().startswith("85e26fb7f380")
    moved = replace(CUBE, cube=replace(CUBE.cube, exclusion_radius=0.2))
    assert moved.settings_hash() != CUBE.settings_hash()
    assert DatasetConfig(**asdict(CUBE)).settings_hash() == CUBE.settings_hash()


@pytest.mark.parametrize(
    ("field", "value"),
    [("peak_friction_min", 0.0), ("optimal_slip_max", 1.0), ("shape_min", 9.0), ("locked_ratio_min", 1.0),
     ("exclusion_radius", -0.1)],
)  # fmt: skip
def test_invalid_cube_settings_name_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"CubeConfig.*{field}"):
        CubeConfig(**{field: value})
