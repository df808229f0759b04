"""scripts/compare_presets.py: later folders replace reruns; the oracle-gap target is judged on the worst pair."""

import json

from compare_presets import _load, _oracle_gap


def _run(scenario: str, policy: str, seed: int, distance: float) -> dict:
    return {"actuator": "slow", "scenario": scenario, "policy": policy, "seed": seed,
            "metrics": {"stopping_distance": distance}}  # fmt: skip


def test_a_later_folder_replaces_the_same_run_and_keeps_the_others(tmp_path) -> None:
    first, second = tmp_path / "a", tmp_path / "b"
    for folder, runs in ((first, [_run("Dry", "mlp", 0, 150.0), _run("Dry", "oracle", 0, 140.0)]),
                         (second, [_run("Dry", "mlp", 0, 141.0)])):  # fmt: skip
        folder.mkdir()
        (folder / "results.json").write_text(json.dumps({"runs": runs}))
    runs = {(r["policy"], r["seed"]): r["metrics"]["stopping_distance"] for r in _load([first, second])}
    assert runs == {("mlp", 0): 141.0, ("oracle", 0): 140.0}


def test_the_oracle_gap_fails_on_one_bad_seed_even_when_the_mean_passes() -> None:
    runs = [_run("Dry", "oracle", k, 100.0) for k in (0, 1, 2)]
    runs += [_run("Dry", "mlp", 0, 100.0), _run("Dry", "mlp", 1, 100.0), _run("Dry", "mlp", 2, 102.5)]  # mean +0.83 %
    by = {(r["actuator"], r["scenario"], r["policy"], r["seed"]): r for r in runs}
    line = _oracle_gap(by, "slow", ["Dry"], [0, 1, 2], "mlp", "Table I", 0.01)
    assert "**FAIL**" in line and "+2.50 % on Dry seed 2" in line and "+0.83 to +0.83 %" in line
    assert "**PASS**" in _oracle_gap(by, "slow", ["Dry"], [0, 1], "mlp", "Table I", 0.01)


def test_targets_bound_the_share_of_pairs_any_policy_can_lower_by_the_pairs_where_mlp_does_not_lock() -> None:
    from compare_presets import targets

    def landing(policy: str, seed: int, locked: float) -> dict:
        figures = {"stopping_distance": 180.0, "reacquire_time_high_to_low": 0.2, "locked_time_high_to_low": locked,
                   "lock_count_high_to_low": float(locked > 0), "second_peak_high_to_low": 0.1,
                   "friction_ratio_high_to_low": 0.9, "tire_safe": True, "longest_lock_at_speed": locked}  # fmt: skip
        return {"actuator": "fast", "scenario": "DW", "policy": policy, "seed": seed, "metrics": figures}

    # mlp locks on one seed of five; the challenger never locks, so it is lower exactly there.
    runs = [landing("mlp", k, 0.05 if k == 3 else 0.0) for k in range(5)] + [landing("probe", k, 0.0) for k in range(5)]
    text = targets(runs, "probe")
    assert "mlp's locked time is 0 on 4 of 5 high-to-low pairs" in text
    assert "at most 1/5 can be lower (the 80 % target cannot be met)" in text
    assert "locked time lower on 1/5" in text
