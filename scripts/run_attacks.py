#!/usr/bin/env python3
"""Attack the running graph from inside its domain and print what each attack did (issue 11, items 8-11).

Each attack is one short landing (Dry, policy mlp, seed 0, lockstep, ``--max-time`` s of sim time)
with the attacker of :mod:`ebrake_bringup.attacker` in the domain, plus one run without it. Printed
per run (JSON, also written to ``OUT/attacks.json``): sim time reached and wall time, locked-wheel
steps (true slip >= 0.95 on a wheel), steps the controller answered without measurements, missed
lockstep steps, the simulator's foreign / early command counters, the controller's and estimator's
rejection counters, and the peak RSS of each node (MiB, psutil, sampled every orchestrator turn).

Usage: ``python scripts/run_attacks.py [--only none impostor future flood bigstring] [--out out/attacks]``.
Refuses an OUT that already holds results.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from ebrake_bringup.attacker import KINDS

LOCK_SLIP = 0.95
"""controller.yaml ``lock_slip``: a wheel at or above this true slip counts as locked."""
COUNTS = {"flood": 100_000, "bigstring": 300}


class PeakRss:
    """GraphHook: peak resident memory of each node process over the run, MiB."""

    def __init__(self) -> None:
        self.peak: dict[str, float] = {}
        self.last: dict[str, float] = {}

    def poll(self, run) -> None:
        import psutil

        for proc in run.group.nodes:
            if proc.returncode is not None or proc.process is None:
                continue
            try:
                rss = psutil.Process(proc.process.pid).memory_info().rss / 2**20
            except psutil.Error:
                continue
            self.last[proc.name] = round(rss, 1)
            self.peak[proc.name] = max(self.peak.get(proc.name, 0.0), round(rss, 1))


def figures(bag: Path) -> dict:
    """Locked-wheel steps, steps and the last /diagnostics counters of a run, from its bag."""
    from ebrake_bringup.bag import iter_messages

    slips: dict[int, tuple[float, float]] = {}
    diagnostics: dict[str, dict[str, str]] = {}
    for topic, _, msg in iter_messages(bag, ["/ground_truth", "/diagnostics"]):
        if topic == "/ground_truth":
            if msg.step < 10**6:
                slips[int(msg.step)] = (float(msg.slip[0]), float(msg.slip[1]))
        else:
            for entry in msg.status:
                diagnostics[entry.name] = {kv.key: kv.value for kv in entry.values}
    slip = np.array([slips[k] for k in sorted(slips)]) if slips else np.zeros((0, 2))
    ctl = diagnostics.get("controller: inputs", {})
    sim = diagnostics.get("sim: inputs", {})
    est = diagnostics.get("estimator: inputs", {})
    return {
        "steps": len(slips),
        "locked_wheel_steps": int((slip >= LOCK_SLIP).any(axis=1).sum()),
        "answered_without_measurements": int(ctl.get("answered without measurements", 0)),
        "controller_rejected": int(ctl.get("rejected_total", 0)),
        "estimator_rejected": int(est.get("rejected_total", 0)),
        "sim_foreign_commands": int(sim.get("foreign_commands", 0)),
        "sim_early_commands": int(sim.get("early_commands", 0)),
        "sim_missed_steps": int(sim.get("missed_steps", 0)),
    }


def run_attack(kind: str, out: Path, max_time: float, timeout: float) -> dict:
    from ebrake_bringup.attacker import AttackerHook
    from ebrake_bringup.graph_run import GraphRunConfig
    from ebrake_bringup.orchestrator import run_graph

    rss = PeakRss()
    hooks: tuple = (rss,)
    attacker = None
    if kind != "none":
        attacker = AttackerHook(kind, COUNTS.get(kind, 1))
        hooks = (attacker, rss)
    # Generous start bounds: on a loaded machine the estimator takes tens of seconds to import torch.
    sim_params = {"max_time": max_time, "start_timeout": 120.0}
    config = GraphRunConfig(scenario="Dry", out_dir=out / kind, sim_params=sim_params, timeout=timeout,
                            startup_timeout=120.0, hooks=hooks)  # fmt: skip
    start = time.monotonic()
    result: dict = {"attack": kind}
    try:
        run = run_graph(config)
        result["sim_time_s"] = round(run.sim_time, 3)
        result["end_reason"] = run.final_status.reason if run.final_status else None
    except (TimeoutError, RuntimeError) as exc:
        result["error"] = str(exc).splitlines()[0]
    result["wall_s"] = round(time.monotonic() - start, 1)
    bag = out / kind / "bag"
    if bag.exists():
        result.update(figures(bag))
    result["peak_rss_mib"] = rss.peak
    result["last_rss_mib"] = rss.last
    if attacker is not None:
        result["attacker_sent"] = attacker.sent
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=("none", *KINDS), default=["none", *KINDS])
    parser.add_argument("--out", type=Path, default=Path("out/attacks"))
    parser.add_argument("--max-time", type=float, default=1.0, help="sim time of each landing, s")
    parser.add_argument("--timeout", type=float, default=300.0, help="wall bound of each run, s")
    args = parser.parse_args(argv)
    if args.out.exists() and any(args.out.iterdir()):
        print(f"run_attacks: {args.out} already holds results; choose another --out", file=sys.stderr)
        return 2
    if not (0.0 < args.max_time <= 3600.0 and args.timeout > 0.0):
        print("run_attacks: --max-time must be in (0, 3600] s and --timeout > 0 s", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    results = []
    for kind in args.only:
        result = run_attack(kind, args.out, args.max_time, args.timeout)
        print(json.dumps(result), flush=True)
        results.append(result)
    (args.out / "attacks.json").write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
