"""The scenario filter of scripts/transition_sensitivity.py against the Table I names read as surface sequences."""

from transition_sensitivity import TABLE_I, has_high_to_low

from ebrake_sim.runway import load_scenario

PEAK_RANK = {"S": 0, "W": 1, "D": 2}
"""Peak friction order of the reference roads: snow 0.19 < wet 0.80 < dry 1.17 (Burckhardt mu*)."""


def test_high_to_low_filter_matches_the_table_i_names() -> None:
    for name in TABLE_I:
        letters = "SWD"[("Snow", "Wet", "Dry").index(name)] if name in ("Snow", "Wet", "Dry") else name
        ranks = [PEAK_RANK[letter] for letter in letters]
        expected = any(after < before for before, after in zip(ranks, ranks[1:], strict=False))
        assert has_high_to_low(load_scenario(name)) == expected, name


def test_split_mu_drop_on_one_wheel_counts() -> None:
    from ebrake_sim.runway import parse_scenario

    doc = {
        "name": "split",
        "segments": [{"start": 0.0, "left": "dry", "right": "dry"}, {"start": 50.0, "left": "dry", "right": "snow"}],
    }
    assert has_high_to_low(parse_scenario(doc))
