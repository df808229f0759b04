"""Friction laws against their closed forms and a dense numeric argmax; physical validation of parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ebrake_common.friction import ROADS, TABLE_ROADS, Burckhardt, road
from ebrake_common.friction_law import FrictionLaw, grid_peak
from ebrake_sim.kiencke import KIENCKE_ROADS, Kiencke
from ebrake_sim.magic_formula import MAGIC_FORMULA_ROADS, Pacejka

ALL_LAWS = {**TABLE_ROADS, **MAGIC_FORMULA_ROADS, **KIENCKE_ROADS}
PEAKED = {name: law for name, law in ALL_LAWS.items() if law.has_interior_peak}
DENSE = np.linspace(0.0, 1.0, 1_000_001)  # step 1e-6: the argmax of mu on it is within 1e-6 of lambda*


def _dense_argmax(law: FrictionLaw) -> float:
    return float(DENSE[int(np.argmax(law.mu(DENSE)))])


@pytest.mark.parametrize("name", sorted(ALL_LAWS))
def test_every_law_is_non_negative_on_the_slip_range_and_follows_the_interface(name):
    law = ALL_LAWS[name]
    assert isinstance(law, FrictionLaw)
    mu = law.mu(DENSE)
    assert mu[0] == 0.0 and np.all(mu >= 0.0)
    assert law.peak_friction == pytest.approx(float(mu.max()), abs=1e-9)


@pytest.mark.parametrize("name", sorted(PEAKED))
def test_optimal_slip_is_the_dense_argmax_and_the_slope_vanishes_there(name):
    law = PEAKED[name]
    assert 0.0 < law.optimal_slip < 1.0
    assert law.optimal_slip == pytest.approx(_dense_argmax(law), abs=1.5e-6)
    assert law.dmu_dslip(law.optimal_slip) == pytest.approx(0.0, abs=1e-8)
    assert grid_peak(law.mu)[0] == pytest.approx(law.optimal_slip, abs=1e-5)


def test_burckhardt_table_peaks_match_the_closed_form_and_published_values():
    for name, curve in TABLE_ROADS.items():
        if curve.has_interior_peak:
            assert curve.optimal_slip == math.log(curve.b1 * curve.b2 / curve.b3) / curve.b2, name
    # DESIGN.md: cobblestone dry peaks near 0.40; the paper's dry/wet/snow are asphalt dry/wet and snow.
    assert round(TABLE_ROADS["cobblestone_dry"].optimal_slip, 2) == 0.40
    for paper, table in (("dry", "asphalt_dry"), ("wet", "asphalt_wet"), ("snow", "snow")):
        assert ROADS[paper] == TABLE_ROADS[table] == road(table.upper())


def test_ice_rises_to_the_end_of_the_slip_range():
    ice = TABLE_ROADS["ice"]
    assert not ice.has_interior_peak and ice.optimal_slip == 1.0
    rising = np.diff(ice.mu(DENSE))
    assert np.all(rising >= 0.0) and np.all(rising[:10_000] > 0.0)  # flat once exp(-b2 lambda) is below an ulp
    assert ice.peak_friction == pytest.approx(0.05 * (1.0 - math.exp(-306.39)))


@pytest.mark.parametrize("shape", [1.2, 1.65, 1.9, 2.0, 2.05])
def test_pacejka_peak_without_curvature_is_at_tan_pi_over_2c(shape):
    law = Pacejka(stiffness=12.0, shape=shape, peak=0.9, curvature=0.0)
    assert law.optimal_slip == pytest.approx(math.tan(math.pi / (2.0 * shape)) / 12.0, rel=1e-14)
    assert law.peak_friction == pytest.approx(0.9, rel=1e-14)


@pytest.mark.parametrize("name", sorted(MAGIC_FORMULA_ROADS))
def test_pacejka_peak_value_is_d(name):
    law = MAGIC_FORMULA_ROADS[name]
    assert law.peak_friction == pytest.approx(law.peak, rel=1e-14)


def test_kiencke_closed_form_and_from_peak_round_trip():
    law = Kiencke.from_peak(18.0, 0.15, 0.7)
    assert law.optimal_slip == pytest.approx(0.15, rel=1e-14)
    assert law.peak_friction == pytest.approx(0.7, rel=1e-14)
    assert law.dmu_dslip(0.0) == pytest.approx(18.0, rel=1e-14)


@pytest.mark.parametrize("name", sorted(ALL_LAWS))
def test_slope_and_scalar_functions_agree_with_the_curve(name):
    law = ALL_LAWS[name]
    slip = np.linspace(0.01, 0.99, 99)
    h = 1e-6
    numeric = (law.mu(slip + h) - law.mu(slip - h)) / (2 * h)
    np.testing.assert_allclose(law.dmu_dslip(slip), numeric, rtol=1e-5, atol=1e-7)
    mu, abs_slope = law.scalar_functions()
    for lam in slip:
        assert mu(lam) == pytest.approx(law.mu(lam), rel=1e-13, abs=1e-15)
        assert mu(-lam) == -mu(lam)  # odd extension to negative slip
        assert abs_slope(lam) == pytest.approx(abs(law.dmu_dslip(lam)), rel=1e-12, abs=1e-12)
        assert abs_slope(-lam) == pytest.approx(abs_slope(lam), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Burckhardt(0.5, 2.0, 1.5), r"Burckhardt\.b3 must be < b1 b2 .*negative for every slip"),
        (lambda: Burckhardt(0.4, 33.7, 0.5), r"Burckhardt\.b3 must be <= b1 \(1 - exp\(-b2\)\).*friction >= 0"),
        (lambda: Burckhardt(2.0, 6.0, 0.01), r"Burckhardt\.b3 must be > b1 b2 exp\(-b2\).*inside slip \(0, 1\)"),
        (lambda: Burckhardt(-1.0, 6.0, 0.1), r"Burckhardt\.b1 must be a finite number > 0"),
        (lambda: Pacejka(10.0, 1.0, 1.0, 0.0), r"Pacejka\.shape must be a finite number > 1"),
        (lambda: Pacejka(10.0, 1.9, 1.0, 1.5), r"Pacejka\.curvature must be a finite number <= 1"),
        (lambda: Pacejka(10.0, 1.9, 2.5, 0.0), r"Pacejka\.peak must be a finite number in \(0, 2\]"),
        (lambda: Pacejka(1.0, 1.9, 1.0, 0.0), r"Pacejka\.stiffness must put the friction peak inside slip"),
        (lambda: Pacejka(20.0, 3.0, 1.0, 0.0), r"Pacejka\.shape must keep the friction >= 0"),
        (lambda: Pacejka(math.nan, 1.9, 1.0, 0.0), r"Pacejka\.stiffness must be a finite number > 0"),
        (lambda: Kiencke(20.0, 0.9, 1.0), r"Kiencke\.c1 must be a finite number > 1"),
        (lambda: Kiencke(20.0, 100.0, -20.0), r"Kiencke\.c2 must be a finite number > -20"),
        (lambda: Kiencke(200.0, 100.0, 1.0), r"Kiencke\.slope must give a peak friction"),
        (lambda: Kiencke.from_peak(20.0, 1.2, 0.5), r"Kiencke\.from_peak\.optimal_slip must be a finite number in"),
    ],
)
def test_unphysical_parameters_are_refused_naming_the_field(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_unknown_road_lists_the_table():
    with pytest.raises(ValueError, match=r"surface must be one of .*cobblestone_wet.*got 'gravel'"):
        road("gravel")
