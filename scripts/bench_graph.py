"""Graph against in-process loop, side by side: per-step cost, their ratio, real-time factor, start-up, CPU share.

Each repetition runs the same landing (lockstep, 1 kHz, S = 500, mlp, seed 0):

- ``scripts/run_landing.py`` as a user runs it (recorder on, report written): start of the command to the
  simulator's first step (the orchestrator's monotonic time of the step-0 status, an upper bound by up to
  one 50 ms turn of its loop) and its real-time factor;
- the graph through :func:`run_graph` with the recorder: wall and CPU time per step, each node's share of
  the CPU (psutil, process and children, counted from the first step to the last status);
- the graph without the recorder: real-time factor;
- the in-process loop (:func:`run_closed_loop`): wall and CPU time per step.

CPU time per step is the figure to compare on a loaded machine: wall time per step there also counts the
time the node processes waited for a core. Prints one JSON document (medians and every run) and a table.

Example::

    python scripts/bench_graph.py --runs 5
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

SCRIPTS = Path(__file__).resolve().parent
NODES = ("sim", "controller", "estimator", "recorder")


class CpuProbe:
    """A graph hook that keeps each node's CPU seconds (process and children) at the first status and the last poll."""

    def __init__(self) -> None:
        self.start: dict[str, float] | None = None
        self.latest: dict[str, float] = {}

    @staticmethod
    def _cpu(pid: int) -> float:
        try:
            proc = psutil.Process(pid)
            procs = [proc, *proc.children(recursive=True)]
            return sum(p.cpu_times().user + p.cpu_times().system for p in procs)
        except psutil.NoSuchProcess:
            return float("nan")

    def poll(self, run) -> None:
        if not run.statuses:
            return
        now = {n.name: self._cpu(n.process.pid) for n in run.group.nodes if n.name in NODES and n.returncode is None}
        if self.start is None:
            self.start = now
        else:
            self.latest.update({name: cpu for name, cpu in now.items() if cpu == cpu})

    def roll_cpu(self) -> dict[str, float]:
        """CPU seconds of each node between the first status and the last poll."""
        start = self.start or {}
        return {name: self.latest[name] - start[name] for name in self.latest if name in start}


def _graph(scenario: str, record: bool, probe: CpuProbe | None) -> dict:
    from ebrake_bringup.graph_run import GraphRunConfig
    from ebrake_bringup.orchestrator import run_graph

    with tempfile.TemporaryDirectory(prefix="bench_graph_") as out:
        hooks = (probe,) if probe is not None else ()
        # Generous start-up bounds: start-up on a loaded machine can take over the default 30 s; the roll is measured.
        config = GraphRunConfig(
            scenario=scenario,
            out_dir=Path(out),
            record=record,
            sim_params={"start_timeout": 120.0},
            startup_timeout=120.0,
            hooks=hooks,
        )
        run = run_graph(config)
    steps = int(run.final_status.step)
    figures = {
        "steps": steps,
        "wall_s": round(run.wall_time, 3),
        "rtf": round(run.real_time_factor, 3),
        "wall_us_per_step": round(run.wall_time / steps * 1e6, 1),
        "missed_steps": int(run.final_status.missed_steps),
        "stopping_distance_m": float(run.final_status.stopping_distance),
    }
    if probe is not None:
        cpu = probe.roll_cpu()
        total = sum(cpu.values())
        figures["cpu_us_per_step"] = round(total / steps * 1e6, 1)
        figures["cpu_us_per_step_by_node"] = {n: round(c / steps * 1e6, 1) for n, c in cpu.items()}
        figures["cpu_share"] = {n: round(c / total, 3) for n, c in cpu.items()} if total > 0 else {}
    return figures


def _command(scenario: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench_graph_cmd_") as out:
        started = time.monotonic()
        proc = subprocess.run(
            [sys.executable, str(SCRIPTS / "run_landing.py"), "--scenario", scenario, "--out", str(Path(out) / "run")],
            capture_output=True,
            text=True,
            timeout=900,
        )
        ended = time.monotonic()
    if proc.returncode != 0:  # reported, not fatal: run_landing.py keeps the default start-up bounds
        return {"failed": proc.stderr.strip().splitlines()[0][:300], "command_wall_s": round(ended - started, 2)}
    info = json.loads(proc.stdout[: proc.stdout.rindex("}") + 1])
    return {
        "start_to_first_step_s": round(info["first_step_monotonic_s"] - started, 3),
        "rtf": info["real_time_factor"],
        "command_wall_s": round(ended - started, 2),
    }


def _in_process(scenario: str) -> dict:
    from ebrake_bringup.closed_loop import run_closed_loop
    from ebrake_common.aircraft import load_aircraft
    from ebrake_controller.parameters import load_controller_config
    from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor

    pipeline = EstimatorPipeline(load_predictor(), load_aircraft())
    config = load_controller_config(policy="mlp")
    run_closed_loop(scenario, config, pipeline, seed=0)  # warm: first-call allocations
    wall, cpu = time.perf_counter(), time.process_time()
    result = run_closed_loop(scenario, config, pipeline, seed=0)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    steps = len(result.landing.step) - 1
    return {
        "steps": steps,
        "wall_us_per_step": round(wall / steps * 1e6, 1),
        "cpu_us_per_step": round(cpu / steps * 1e6, 1),
        "rtf": round(result.landing.stopping_time / wall, 1),
        "stopping_distance_m": float(result.landing.stopping_distance),
    }


def _median(runs: list[dict], key: str) -> float:
    return round(statistics.median(r[key] for r in runs), 3)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5, help="repetitions (medians are printed), >= 1")
    parser.add_argument("--scenario", default="DSW", help="scenario name or YAML path")
    parser.add_argument("--skip-command", action="store_true", help="no run_landing.py runs (no start-up figure)")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error(f"argument --runs: must be >= 1, got {args.runs}")
    load = psutil.getloadavg()
    runs: dict[str, list[dict]] = {"command": [], "graph_recorder": [], "graph_no_recorder": [], "in_process": []}
    for i in range(args.runs):
        if not args.skip_command:
            runs["command"].append(_command(args.scenario))
        runs["graph_recorder"].append(_graph(args.scenario, True, CpuProbe()))
        runs["graph_no_recorder"].append(_graph(args.scenario, False, None))
        runs["in_process"].append(_in_process(args.scenario))
        print(f"[bench_graph] repetition {i + 1}/{args.runs} done", file=sys.stderr)
    graph, local = runs["graph_recorder"], runs["in_process"]
    shares = {n: statistics.median(r["cpu_share"].get(n, 0.0) for r in graph) for n in NODES}
    median = {
        "graph_wall_us_per_step": _median(graph, "wall_us_per_step"),
        "graph_cpu_us_per_step": _median(graph, "cpu_us_per_step"),
        "in_process_wall_us_per_step": _median(local, "wall_us_per_step"),
        "in_process_cpu_us_per_step": _median(local, "cpu_us_per_step"),
        "rtf_recorder": _median(graph, "rtf"),
        "rtf_no_recorder": _median(runs["graph_no_recorder"], "rtf"),
        "cpu_share": {n: round(v, 3) for n, v in shares.items()},
    }
    median["ratio_wall"] = round(median["graph_wall_us_per_step"] / median["in_process_wall_us_per_step"], 2)
    median["ratio_cpu"] = round(median["graph_cpu_us_per_step"] / median["in_process_cpu_us_per_step"], 2)
    done = [r for r in runs["command"] if "failed" not in r]
    if done:
        median["start_to_first_step_s"] = _median(done, "start_to_first_step_s")
        median["rtf_command"] = _median(done, "rtf")
        median["command_runs"] = f"{len(done)} of {len(runs['command'])}"
    doc = {
        "scenario": args.scenario,
        "runs": args.runs,
        "load_average_at_start": [round(x, 2) for x in load],
        "load_average_at_end": [round(x, 2) for x in psutil.getloadavg()],
        "cpus": psutil.cpu_count(),
        "median": median,
        "all": runs,
    }
    print(json.dumps(doc, indent=2))
    m = median
    print(f"\n{'':34}{'graph':>12}{'in-process':>12}{'ratio':>8}")
    print(f"{'wall per step, us':34}{m['graph_wall_us_per_step']:>12}{m['in_process_wall_us_per_step']:>12}"
          f"{m['ratio_wall']:>8}")  # fmt: skip
    print(f"{'CPU per step, us (all procs)':34}{m['graph_cpu_us_per_step']:>12}{m['in_process_cpu_us_per_step']:>12}"
          f"{m['ratio_cpu']:>8}")  # fmt: skip
    print(f"real-time factor: with recorder {m['rtf_recorder']}, without {m['rtf_no_recorder']}"
          + (f", run_landing.py {m['rtf_command']}" if "rtf_command" in m else ""))  # fmt: skip
    if "start_to_first_step_s" in m:
        print(f"start of run_landing.py to first sim step: {m['start_to_first_step_s']} s ({m['command_runs']} runs)")
    print("CPU share: " + ", ".join(f"{n} {v:.0%}" for n, v in m["cpu_share"].items()))
    print(f"medians of {args.runs} runs; load average {doc['load_average_at_start']} -> {doc['load_average_at_end']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
