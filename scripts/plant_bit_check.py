#!/usr/bin/env python3
"""Record the plant's every step over a set of landings, or compare them with a recording to the last bit.

    . scripts/bootstrap.sh && python scripts/plant_bit_check.py record /tmp/before.npz
    # change the plant
    python scripts/plant_bit_check.py compare /tmp/before.npz

For a change to the plant that must not change its results. The landings: every scenario file
under a set of torque laws (slip PI, constant, bang-bang, unequal wheels) with ideal, noisy and
encoder sensors, the same with ``Plant(fast_path=False)``, some step rates, stop speeds, actuator
presets, a locked start and a diverging roll (``Plant.log_row`` of every step, the sub-step count,
reason, stopping distance and time); and every scenario closed loop (``run_closed_loop``) with
the ``mlp``, ``oracle`` and ``fixed`` policies and two seeds, the other policies on DSW (every
array of the result): 624 landings, a recording of about 0.7 GB. ``compare`` checks each array
with ``np.array_equal`` (NaN equal to NaN, dtype equal), no tolerance, lists the first 40 that
differ and exits 1 if any does.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from ebrake_common.aircraft import load_aircraft
from ebrake_sim.actuator_presets import actuator_preset
from ebrake_sim.landing import LandingConfig, Plant
from ebrake_sim.laws import ConstantTorque, SlipPI
from ebrake_sim.runway import list_scenarios
from ebrake_sim.sensors import load_sensors

AIRCRAFT = load_aircraft()
TRUTH = LandingConfig(sensor_noise=False)
ENCODER = LandingConfig(sensors=dataclasses.replace(load_sensors(), encoder_counts=1024))


def _laws() -> dict[str, Callable[[], Callable]]:
    def bang_bang():
        return lambda m: (8000.0, 8000.0) if (m.step // 50) % 2 == 0 else (0.0, 0.0)

    def unequal():
        return lambda m: (3000.0, 1500.0 + 1000.0 * ((m.step // 200) % 2))

    return {
        "pi": lambda: SlipPI(0.1, AIRCRAFT.wheel_radius, kp=2.0e4, ki=2.0e5, max_torque=8000.0),
        "const": lambda: ConstantTorque(3000.0),
        "bangbang": bang_bang,
        "unequal": unequal,
    }


def _plant_roll(scenario: str, law: Callable, config: LandingConfig, seed: int, fast_path: bool) -> dict:
    plant = Plant(scenario, AIRCRAFT, config, fast_path=fast_path)
    plant.reset(seed)
    rows = []
    while not plant.finished:
        m = plant.measure()
        rows.append(plant.log_row())
        plant.step(law(m))
    rows.append(plant.log_row())
    return {
        "rows": np.array(rows, dtype=float),
        "end": np.array([plant.substeps_taken, plant.step_index, plant.stopping_distance, plant.stopping_time]),
        "reason": np.array(plant.reason),
    }


def plant_landings() -> Iterator[tuple[str, Callable[[], dict]]]:
    """(name, run) of every open-loop landing of the set."""
    laws = _laws()
    for scenario in list_scenarios():
        for law, make in laws.items():
            for sensors, config in (("ideal", TRUTH), ("noisy", LandingConfig()), ("encoder", ENCODER)):
                for fast in (True, False):
                    if not fast and law in ("bangbang", "unequal"):
                        continue
                    name = f"plant/{scenario}/{law}/{sensors}/{'fast' if fast else 'generic'}"
                    yield name, lambda s=scenario, m=make, c=config, f=fast: _plant_roll(s, m(), c, 1, f)
    variants = {
        "250Hz": dataclasses.replace(TRUTH, rate_hz=250.0),
        "2kHz": LandingConfig(rate_hz=2000.0),
        "stop0.5": dataclasses.replace(TRUTH, stop_speed=0.5),
        "locked": dataclasses.replace(TRUTH, initial_slip=1.0, initial_torque=8000.0),
        "medium": LandingConfig(actuator=actuator_preset("medium")),
        "fast": LandingConfig(actuator=actuator_preset("fast")),
        "maxtime": dataclasses.replace(TRUTH, max_time=0.5),
        "touchdown30": LandingConfig(touchdown_speed=30.0),
        "diverged": dataclasses.replace(TRUTH, rate_hz=10.0, max_substeps=1, touchdown_speed=6.0, stop_speed=0.5),
    }
    for scenario in ("Dry", "Snow", "DSW", "split_mu_dry_wet", "OffLaws", "OffSplit"):
        for label, config in variants.items():
            for law in ("pi", "const", "bangbang"):
                name = f"variant/{scenario}/{label}/{law}"
                yield name, lambda s=scenario, m=laws[law], c=config: _plant_roll(s, m(), c, 2, True)


def _arrays(prefix: str, value: object, out: dict) -> None:
    if dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            _arrays(f"{prefix}.{f.name}", getattr(value, f.name), out)
    elif value is not None:
        out[prefix] = np.asarray(value)


def closed_loop_landings() -> Iterator[tuple[str, Callable[[], dict]]]:
    """(name, run) of every closed-loop landing of the set."""
    from ebrake_bringup.closed_loop import run_closed_loop
    from ebrake_controller.parameters import load_controller_config
    from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor, make_predictor

    pipelines = {"mlp": EstimatorPipeline(load_predictor(), AIRCRAFT)}
    pipelines["rls"] = EstimatorPipeline(make_predictor("rls"), AIRCRAFT)

    def run(scenario: str, policy: str, seed: int, actuator: str | None = None) -> dict:
        estimator = pipelines["rls" if policy == "rls" else "mlp"]
        config = load_controller_config(policy=policy)
        out: dict = {}
        _arrays("r", run_closed_loop(scenario, config, estimator, seed=seed, actuator=actuator), out)
        return out

    for scenario in list_scenarios():
        for policy in ("mlp", "oracle", "fixed"):
            for seed in (0, 1):
                yield f"loop/{scenario}/{policy}/{seed}", lambda s=scenario, p=policy, k=seed: run(s, p, k)
    for policy in ("uncertainty_aware", "kalman", "rls", "probe"):
        yield f"loop/DSW/{policy}/0", lambda p=policy: run("DSW", p, 0)
    for scenario in ("DSW", "OffSplit"):
        yield f"loop/{scenario}/mlp/0/fast", lambda s=scenario: run(s, "mlp", 0, "fast")


def _all(only_plant: bool) -> Iterator[tuple[str, Callable[[], dict]]]:
    yield from plant_landings()
    if not only_plant:
        yield from closed_loop_landings()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("mode", choices=("record", "compare"))
    parser.add_argument("file", type=Path, help="recording (.npz)")
    parser.add_argument("--plant-only", action="store_true", help="leave out the closed-loop landings")
    args = parser.parse_args(argv)
    recorded = np.load(args.file) if args.mode == "compare" else None
    unseen = set(recorded.files) if recorded is not None else set()
    fresh: dict[str, np.ndarray] = {}
    differ: list[str] = []
    count = 0
    for name, run in _all(args.plant_only):
        arrays = {f"{name}::{key}": value for key, value in run().items()}
        count += 1
        for key, value in arrays.items():
            if args.mode == "record":
                fresh[key] = value
            elif key not in unseen:
                differ.append(f"{key}: not in the recording")
            else:
                unseen.discard(key)
                old = recorded[key]
                nan = value.dtype.kind == "f" and old.dtype.kind == "f"
                if old.dtype != value.dtype or not np.array_equal(old, value, equal_nan=nan):
                    differ.append(f"{key}: differs")
    if args.mode == "record":
        np.savez_compressed(args.file, **fresh)
        print(f"recorded {count} landings, {len(fresh)} arrays, {sum(a.size for a in fresh.values())} values")
        return 0
    if not args.plant_only:
        differ += [f"{key}: recorded, not produced" for key in sorted(unseen)]
    print(f"compared {count} landings: {len(differ)} arrays differ")
    for line in differ[:40]:
        print("  " + line)
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
