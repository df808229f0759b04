"""Runway scenarios: the 15 of Table I, where their transitions lie, user files, and bad input."""

from __future__ import annotations

import time

import pytest

from ebrake_common.aircraft import load_aircraft
from ebrake_common.friction import ROADS
from ebrake_common.yamlio import MAX_YAML_BYTES
from ebrake_sim.plant import LandingConfig
from ebrake_sim.runway import OFF_FAMILY, Scenario, Segment, list_scenarios, load_scenario

TABLE_I = ["Snow", "Wet", "Dry", "SDS", "SWS", "SWD", "DW", "WSW", "WDW", "WDS", "WD", "DSD", "DWD", "DSW", "SD"]
LETTER = {"S": "snow", "W": "wet", "D": "dry"}


def _sequence(name: str) -> list[str]:
    return [name.lower()] if name in ("Snow", "Wet", "Dry") else [LETTER[c] for c in name]


@pytest.mark.parametrize("name", TABLE_I)
def test_table_one_scenarios_have_their_surface_sequence(name):
    scenario = load_scenario(name)
    assert scenario.name == name
    assert [seg.surfaces for seg in scenario.segments] == [(s, s) for s in _sequence(name)]
    assert load_scenario(name.lower()) == scenario


def test_every_segment_is_reached_in_any_braked_landing():
    """Each transition lies within the shortest roll physically possible: both wheels at the
    highest peak friction of the scenario from touchdown to the stop speed."""
    aircraft, stop = load_aircraft(), LandingConfig().stop_speed
    for name in TABLE_I:
        scenario = load_scenario(name)
        peak = max(ROADS[s].peak_friction for seg in scenario.segments for s in seg.surfaces)
        shortest = aircraft.minimum_roll_distance(peak, stop)
        n = len(scenario.starts)
        for i, start in enumerate(scenario.starts):
            assert start <= shortest * i / n, f"{name}: segment {i} at {start} m may never be reached"


def test_list_and_lookup():
    assert set(TABLE_I) <= set(list_scenarios())
    scenario = load_scenario("DSW")
    assert scenario.surface_at(0.0, 0) == ("dry", ROADS["dry"])
    assert scenario.surface_at(44.999, 1)[0] == "dry"
    assert scenario.surface_at(45.0, 1)[0] == "snow"
    assert scenario.surface_at(1e6, 0) == ("wet", ROADS["wet"])
    with pytest.raises(ValueError, match="wheel must be 0"):
        scenario.surface_at(0.0, 2)


def test_user_file_with_split_mu_and_a_custom_surface(tmp_path):
    path = tmp_path / "ice_patch.yaml"
    path.write_text(
        "name: ice patch\n"
        "surfaces:\n  ice: {b1: 0.05, b2: 306.39, b3: 0.0}\n"
        "segments:\n"
        "  - {start: 0, surface: dry}\n"
        "  - {start: 30, left: ice, right: dry}\n"
        "  - {start: 60, surface: wet}\n"
    )
    scenario = load_scenario(path)
    assert scenario.name == "ice patch"
    assert scenario.surface_at(40.0, 0)[0] == "ice" and scenario.surface_at(40.0, 1)[0] == "dry"
    assert scenario.curves["ice"].b2 == 306.39
    assert load_scenario("split_mu_dry_wet").segments[0].surfaces == ("dry", "wet")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("segments: [{start: 0, surface: dry}, {start: 10, surface: gravel}]",
         r"segments\[1\] surface must be one of \[.*'cobblestone_wet', .*'dry', .*'mf_dry', .*\], got 'gravel'"),
        ("segments: [{start: 5, surface: dry}]", r"segments\[0\].start must be 0 m"),
        ("segments: [{start: 0, surface: dry}, {start: 0, surface: wet}]",
         r"segments\[1\].start must be > segments\[0\].start"),
        ("segments: [{start: 0, surface: dry}, {start: .nan, surface: wet}]", r"segments\[1\].start must be"),
        ("segments: [{start: 0, surface: dry, left: wet}]", "either surface or both left and right"),
        ("segments: [{surface: dry}]", r"segments\[0\].start is missing"),
        ("segments: [{start: zero, surface: dry}]", r"segments\[0\].start must be a number"),
        ("segments: []", "segments must be a non-empty list"),
        ("segment: [{start: 0, surface: dry}]", r"unknown key\(s\) \['segment'\]"),
        ("surfaces: {ice: {b1: 0.05, b2: -3, b3: 0}}\nsegments: [{start: 0, surface: ice}]",
         "surfaces.ice: Burckhardt.b2 must be a finite number > 0"),
        ("surfaces: {neg: {b1: 0.5, b2: 2.0, b3: 1.5}}\nsegments: [{start: 0, surface: neg}]",
         r"surfaces.neg: Burckhardt.b3 must be < b1 b2 = 1.0 \(else the friction is negative"),
        ("surfaces: {g: {law: pacejka, stiffness: 10, shape: 0.8, peak: 1, curvature: 0}}\n"
         "segments: [{start: 0, surface: g}]", r"surfaces.g: Pacejka.shape must be a finite number > 1, got 0.8"),
        ("surfaces: {k: {law: kiencke, slope: 20, c1: 50}}\nsegments: [{start: 0, surface: k}]",
         r"surfaces.k: a kiencke surface takes exactly the keys slope, c1, c2 \(and law\), got c1, slope"),
        ("surfaces: {k: {law: lugre, a: 1}}\nsegments: [{start: 0, surface: k}]",
         r"surfaces.k.law must be one of \['burckhardt', 'kiencke', 'pacejka'\], got 'lugre'"),
        ("surfaces: {k: {law: kiencke, slope: 20, c1: yes, c2: 1}}\nsegments: [{start: 0, surface: k}]",
         r"surfaces.k.c1 must be a number, got True"),
        ("segments: [{start: 0, surface: dry}", "is not valid YAML"),
        ("- just a list", "must hold a mapping at the top level"),
    ],
    ids=["unknown-surface", "first-not-zero", "not-increasing", "nan-start", "both-forms", "no-start", "text-start",
         "empty", "unknown-key", "bad-curve", "negative-friction", "pacejka-shape", "kiencke-keys", "unknown-law",
         "bool-parameter", "malformed-yaml", "not-a-mapping"],
)  # fmt: skip
def test_malformed_scenario_files_name_the_field(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text + "\n")
    with pytest.raises(ValueError, match=message):
        load_scenario(path)


def test_unknown_scenario_name_lists_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown scenario 'DXS'; known scenarios: .*DSW.*"):
        load_scenario("DXS")
    with pytest.raises(FileNotFoundError):
        load_scenario("/nonexistent/runway.yaml")
    with pytest.raises(ValueError, match="segments must hold at least one segment"):
        Scenario("empty", ())
    with pytest.raises(ValueError, match="surface must be one of"):
        Scenario("x", (Segment(0.0, ("dry", "tarmac")),))


BOMB = """a: &a [x, x, x, x, x, x, x, x, x]
b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]
c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]
d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]
e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]
f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]
g: &g [*f, *f, *f, *f, *f, *f, *f, *f, *f]
h: &h [*g, *g, *g, *g, *g, *g, *g, *g, *g]
i: &i [*h, *h, *h, *h, *h, *h, *h, *h, *h]
surfaces: *i
segments: [{start: 0, surface: dry}]
"""


def test_an_alias_bomb_is_refused_at_once(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(BOMB)
    assert len(BOMB) < 600  # 9^9 = 387 million strings if expanded
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"is not valid YAML: aliases are not allowed \(found \*a\)"):
        load_scenario(path)
    assert time.perf_counter() - start < 1.0


def test_an_oversized_file_is_refused_before_parsing(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text("segments: [{start: 0, surface: dry}]\n" + "# padding\n" * (MAX_YAML_BYTES // 10 + 1))
    with pytest.raises(ValueError, match=rf"must be at most {MAX_YAML_BYTES} bytes, got \d+"):
        load_scenario(path)


@pytest.mark.parametrize("name", OFF_FAMILY)
def test_off_family_scenarios_load_with_their_laws(name):
    scenario = load_scenario(name)
    assert scenario.name == name
    used = {s for seg in scenario.segments for s in seg.surfaces}
    laws = {type(scenario.curves[s]).__name__ for s in used}
    assert used - set(ROADS), "an off-family runway uses surfaces beyond the paper's three"
    for surface in used:
        curve = scenario.curves[surface]
        assert 0.0 < curve.optimal_slip <= 1.0 and curve.peak_friction > 0.0
    if name == "OffTable":
        assert {"cobblestone_wet", "concrete_dry", "ice"} <= used and laws == {"Burckhardt"}
    if name == "OffLaws":
        assert {"Pacejka", "Kiencke"} <= laws


def test_road_scenario_takes_a_shipped_scenario_or_one_named_surface_under_both_wheels() -> None:
    from ebrake_common.friction import TABLE_ROADS
    from ebrake_sim.runway import road_scenario

    assert road_scenario("DSW") == load_scenario("DSW")
    single = road_scenario("cobblestone_wet")
    assert [seg.surfaces for seg in single.segments] == [("cobblestone_wet", "cobblestone_wet")]
    assert single.curves["cobblestone_wet"] == TABLE_ROADS["cobblestone_wet"]
    with pytest.raises(ValueError, match="gravel"):
        road_scenario("gravel")
