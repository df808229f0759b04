#!/usr/bin/env python3
"""Run the fault-injection scenarios through the real graph and print / write what they measured.

Each scenario (``ebrake_bringup.faults.SCENARIOS``) is one short landing (Dry, mlp, seed 0) in its
own ROS domain with its faults: an injector node between the nodes, kills, a restart, a pause,
bad parameters. The figures are those of docs/faults.md; ``tests/ros/test_faults.py`` runs the
same scenarios and asserts the requirements on them.

Usage::

    python scripts/run_faults.py [--only estimator_restart measurements ...] [--out out/faults]

Writes ``<out>/figures.json`` (every figure of every scenario) and ``<out>/table.md`` (the table
of docs/faults.md), and prints the table.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from ebrake_bringup.faults import MEASUREMENT_INPUT_WAIT, SCENARIOS, ScenarioResult
from ebrake_bringup.graph_run import NodeFailedError


def _bounds(figures: dict) -> str:
    b = figures["bounds"]
    worst = max(b["above_cap"], b["below_zero"])
    return f"{b['nan_commands']} NaN, worst outside [0, cap] {worst:.1e} N m over {b['answered']} commands"


def rows(results: dict[str, ScenarioResult]) -> list[tuple[str, str, str, str]]:
    """(fault, expected behaviour, measured figure, scenario) rows of the docs table."""
    out = []
    if "estimator_restart" in results:
        f = results["estimator_restart"].figures
        out.append(
            (
                "1a. estimator SIGKILLed mid-roll (t = 0.3 s)",
                "fallback set point (0.06) within 50 ms of sim time, reason in status; roll goes on at speed",
                f"fallback {f['time_to_fallback_ms']} ms after the first missing tick "
                f'({f["fallback_after_last_estimate_ms"]} ms after the last estimate), status "estimate stale"; '
                f"{f['outage_sim_s']} s sim in fallback, {f['outage_not_fallback']} steps not in fallback, "
                f"{f['missed_steps']} missed sim steps; {_bounds(f)}",
                "estimator_restart",
            )
        )
        out.append(
            (
                "1b. estimator restarted (t = 0.4 s)",
                "regulation back by itself once estimates flow",
                f"regulating {f['recovery_ms_after_first_new_estimate']} ms after the new process's first estimate "
                f"(window refill); exit codes: killed {f['killed_exit_code']}, restarted {f['restarted_exit_code']}",
                "estimator_restart",
            )
        )
    if "measurements" in results:
        f = results["measurements"].figures
        for loss, what in (("wheel loss", "/wheel_states"), ("speed loss", "/ground_speed")):
            g = f[loss]
            out.append(
                (
                    f"2a. {what} lost for 100 ms",
                    "hold <= 20 ms, then both wheels released to the pilot's demand, said in status; recover on data",
                    f"released after {g['time_to_release_ms']} ms (bound {g['release_bound_ms']}); "
                    f"torque - pilot demand {g['worst_gap_to_pilot_demand_Nm']} N m; "
                    f"back {g['recovery_ms_after_data_returns']} ms after data returns",
                    "measurements",
                )
            )
        g = f["both loss"]
        out.append(
            (
                "2e. /wheel_states and /ground_speed both lost for 100 ms",
                "steps known from /clock: every step answered (no missed sim step), hold <= 20 ms, then both wheels "
                "released to the pilot's demand, said in status; recover on data",
                f"released after {g['time_to_release_ms']} ms (bound {g['release_bound_ms']}); "
                f"torque - pilot demand {g['worst_gap_to_pilot_demand_Nm']} N m; "
                f"{g['answered_without_measurements']} steps answered from /clock ({g['dropped_steps']} dropped), "
                f"missed sim steps {g['missed_steps_in_outage']}; first lost step answered "
                f"{g['first_lost_step_wall_ms']} ms wall after the previous one "
                f"(input_wait {MEASUREMENT_INPUT_WAIT * 1e3:.0f} ms in this scenario, then "
                f"lost_input_wait 2 ms: {g['outage_wall_s']} s wall for the outage); back "
                f"{g['recovery_ms_after_data_returns']} ms after data returns (fallback set point), released again "
                f"{g['released_after_recovery']} steps, regulating on estimates {g['regulating_ms_after_data_returns']}"
                " ms after",
                "measurements",
            )
        )
        c = f["rejected"]["controller"]
        inj = f["injected"]
        late, swapped = f["held"]["wheel late"], f["held"]["speed reordered"]
        out.append(
            (
                "2b. late (6 steps 1 step late), reordered (5 swaps)",
                "late data = missing data: rejected (counter), wheel holds its command, no release",
                f"rejected /wheel_states step {c['/wheel_states step']}, /ground_speed step {c['/ground_speed step']} "
                f"(late {c['/wheel_states step (late)']}, out of order {c['/ground_speed step (out of order)']}); "
                f"held {late['holding_steps']} + {swapped['holding_steps']} steps,"
                f" released {late['released_steps'] + swapped['released_steps']}",
                "measurements",
            )
        )
        out.append(
            (
                "2c. duplicated (10 + 10), out of order (10 replays)",
                "rejected (counter), no effect on the command",
                f"duplicates rejected {c['/wheel_states step (duplicate)']}/{inj['wheel duplicate']} and "
                f"{c['/ground_speed step (duplicate)']}/{inj['speed duplicate']}; worst torque error vs the fault-free "
                f"in-process loop {f['benign_worst_torque_error_Nm']:.1e} N m",
                "measurements",
            )
        )
        e = f["rejected"]["estimator"]
        v = f["value_faults"]
        out.append(
            (
                "3a. NaN, inf, negative, 1e300 on /wheel_states, /ground_speed (11 values)",
                "rejected with log line + counter in controller and estimator; wheel holds; nothing crashes",
                f"controller/estimator counters: angular_rate[0] {c['/wheel_states angular_rate[0]']}/"
                f"{e['/wheel_states angular_rate[0]']}, brake_torque[1] {c['/wheel_states brake_torque[1]']}/"
                f"{e['/wheel_states brake_torque[1]']}, speed {c['/ground_speed speed']}/{e['/ground_speed speed']}; "
                f"{v['holding_steps']} of {v['steps']} faulted steps held, {v['released_steps']} released; "
                f"{_bounds(f)}",
                "measurements",
            )
        )
        out.append(
            (
                "4a. sensor stamps +1 s, -0.5 s, jump back 5 ms, +1e6 s; step +1e9",
                "rejected (stamp does not match step), counter, log line",
                f"controller/estimator: /wheel_states header.stamp {c['/wheel_states header.stamp']}/"
                f"{e['/wheel_states header.stamp']}, /ground_speed header.stamp {c['/ground_speed header.stamp']}/"
                f"{e['/ground_speed header.stamp']}",
                "measurements",
            )
        )
    if "estimates" in results:
        f = results["estimates"].figures
        values = {k: v for k, v in f["fallback"].items() if not k.startswith("header.stamp")}
        stamps = {k: v for k, v in f["fallback"].items() if k.startswith("header.stamp")}
        r = f["rejected_estimates"]

        def worst(entries: dict, key: str) -> float:
            return max(e[key] for e in entries.values())

        out.append(
            (
                "3b. NaN, inf, -0.1, 1e300 optimal_slip; NaN sigma; -1 normalized_sigma; status 99 (left wheel)",
                "fallback within 50 ms, reason in status, other wheel unaffected; recover at the next good tick",
                f"fallback {worst(values, 'time_to_fallback_ms')} ms after the bad tick (worst of {len(values)}), back "
                f"{worst(values, 'recovered_after_ms')} ms later; counters optimal_slip {r['optimal_slip']}, sigma "
                f"{r['sigma']}, normalized_sigma {r['normalized_sigma']}, status {r['status']}",
                "estimates",
            )
        )
        out.append(
            (
                "4b. estimate stamps +1 s (future), -0.2 s (stale), jump back 30 ms",
                "fallback within 50 ms, reason in status",
                f"fallback {worst(stamps, 'time_to_fallback_ms')} ms after the bad tick (worst of {len(stamps)}), back "
                f"{worst(stamps, 'recovered_after_ms')} ms later; counter header.stamp {r['header.stamp']}",
                "estimates",
            )
        )
        out.append(
            (
                "2d. estimate duplicated, out of order, wheel 7, step +1e6",
                "rejected (counter); the previous estimate (< 50 ms old) stays in use",
                f"fallback steps {sum(f['no_fallback'].values())}; counters step {r['step']}, wheel {r['wheel']}",
                "estimates",
            )
        )
        cmd = f["commands"]
        out.append(
            (
                "3c. NaN, inf, -5, 1e300, 9000 N m on /brake_command",
                "sim rejects (log line, SimStatus.rejected_commands), holds the last valid command",
                f"rejected {cmd['rejected_by_sim']} of {cmd['injected']}, each logged with topic, field and value; "
                f"applied torque above max {f['bounds']['applied_above_max']} N m",
                "estimates",
            )
        )
        bad = sum(len(v) for k, v in f["parameters"].items() if k != "good")
        refused = sum(1 for k, v in f["parameters"].items() if k != "good" for p in v if not p["successful"])
        good = all(p["successful"] for p in f["parameters"]["good"])
        counted = sum(f["parameter_counters"].values())
        out.append(
            (
                "5. runtime parameters out of range, wrong type, startup-only (controller 7, estimator 4, sim 4)",
                "refused with the reason, logged and counted; running configuration kept; nothing crashes",
                f"refused {refused} of {bad}, counted {counted}; a valid update accepted: {good}; missed steps "
                f"{f['missed_steps']}; all nodes exit 0",
                "estimates",
            )
        )
    if "delay_and_recorder" in results:
        f = results["delay_and_recorder"].figures
        out.append(
            (
                f"6. controller stopped (SIGSTOP) {f['paused_wall_s']} s wall at t = 0.3 s, lockstep_timeout "
                f"{f['lockstep_timeout_s']} s",
                "sim misses steps (counted), holds the last valid command; controller catches up by itself",
                f"missed {f['missed_steps'] - f['missed_before_pause']} steps "
                f"({f['missed_before_pause']} before the pause); {_bounds(f)}; roll ended {f['end_reason']}",
                "delay_and_recorder",
            )
        )
        acked = sum(f["acknowledged_at_kill"].values())
        lost = sum(f["lost_acknowledged"].values())
        out.append(
            (
                "7. recorder SIGKILLed (t = 0.6 s)",
                "bag readable, no acknowledged message lost; the roll goes on",
                f"{lost} of {acked} acknowledged messages lost; bag read back, ground truth steps contiguous: "
                f"{f['ground_truth_contiguous']}",
                "delay_and_recorder",
            )
        )
    if "node_failure" in results:
        f = results["node_failure"].figures
        out.append(
            (
                "8. controller SIGKILLed, not a planned fault",
                "orchestrator fails naming the node, leaves no process",
                f"NodeFailedError names {f['failed_node']!r}; {len(f['left_behind'])} processes left; "
                f"{f['wall_s_from_kill_to_return']} s wall from kill to return",
                "node_failure",
            )
        )
    return out


def table(results: dict[str, ScenarioResult]) -> str:
    """The markdown table of docs/faults.md."""
    lines = [
        "| fault | expected behaviour | measured | reproduce |",
        "|---|---|---|---|",
    ]
    ordered = sorted(rows(results), key=lambda row: row[0].split(" ", 1)[0])  # by fault number: 1a, 1b, 2a, ...
    for fault, expected, measured, scenario in ordered:
        command = f"`python scripts/run_faults.py --only {scenario}`"
        lines.append(f"| {fault} | {expected} | {measured} | {command} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", choices=sorted(SCENARIOS), default=list(SCENARIOS), help="scenarios")
    parser.add_argument("--out", type=Path, default=Path("out/faults"), help="folder (replaced)")
    args = parser.parse_args(argv)
    if args.out.exists():
        shutil.rmtree(args.out)
    args.out.mkdir(parents=True)
    results: dict[str, ScenarioResult] = {}
    started = time.monotonic()
    for name in args.only:
        print(f"run_faults: {name} ...", file=sys.stderr, flush=True)
        try:
            results[name] = SCENARIOS[name](args.out / name)
        except NodeFailedError as exc:
            print(f"run_faults: scenario {name} failed: {exc}", file=sys.stderr)
            return 1
        print(f"run_faults: {name} done in {results[name].wall_time:.1f} s", file=sys.stderr, flush=True)
    figures = {name: {**r.figures, "wall_time_s": round(r.wall_time, 1)} for name, r in results.items()}
    (args.out / "figures.json").write_text(json.dumps(figures, indent=2, default=str))
    text = table(results)
    (args.out / "table.md").write_text(text + "\n")
    print(text)
    print(f"\n{len(results)} scenarios in {time.monotonic() - started:.0f} s; figures in {args.out / 'figures.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
