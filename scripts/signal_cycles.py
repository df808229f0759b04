"""Randomized start/stop-signal cycles over the nodes and the orchestrator; prints the bad exits as JSON.

What a cycle does and what a bad exit is: ``ebrake_bringup.signal_cycles``. Each graph cycle signals
4 processes (estimator, controller, sim, recorder), each orchestrator cycle one ``run_landing.py``.

Example (the long run of docs/faults.md)::

    python scripts/signal_cycles.py --graph-cycles 60 --orchestrator-cycles 20 --out out/signal_cycles

``--before`` starts the processes without holding their stop signals during start-up and with the
recorder given by ``--record-script``: how code without ``ebrake_common.ros.shutdown`` is measured (source
the other checkout's ``install/setup.bash`` after this one's so its nodes are found first).
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from collections import Counter
from pathlib import Path

from ebrake_bringup.domain import reserve_domain_id
from ebrake_bringup.interrupts import EXIT_INTERRUPTED, Interrupted, StopOnSignals
from ebrake_bringup.recorder import RECORD_SCRIPT
from ebrake_bringup.signal_cycles import graph_cycle, orchestrator_cycle


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--graph-cycles", type=int, default=50, help="cycles of the 4 graph processes")
    parser.add_argument("--orchestrator-cycles", type=int, default=10, help="cycles of run_landing.py")
    parser.add_argument("--seed", type=int, default=0, help="seed of the signal moments and patterns")
    parser.add_argument("--max-delay", type=float, default=6.0, help="latest first signal after a start, s")
    parser.add_argument("--out", type=Path, required=True, help="new folder for the logs and summary.json")
    parser.add_argument("--before", action="store_true", help="measure code without start-up signal holding")
    parser.add_argument(
        "--from-ready", action="store_true", help="draw each moment after the node's first log line, not its start"
    )
    parser.add_argument("--record-script", type=Path, default=RECORD_SCRIPT, help="record.py to run")
    args = parser.parse_args(argv)
    if args.out.exists():
        parser.error(f"--out {args.out} exists; choose a new folder")
    if min(args.graph_cycles, args.orchestrator_cycles) < 0 or not args.max_delay > 0:
        parser.error("cycle counts must be >= 0 and --max-delay > 0")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        return _cycles(args)
    except Interrupted as exc:
        print(f"signal_cycles: interrupted ({exc}); the processes of the current cycle were stopped", file=sys.stderr)
        return EXIT_INTERRUPTED


def _cycles(args: argparse.Namespace) -> int:
    rng = random.Random(args.seed)
    outcomes = []
    started = time.monotonic()
    with StopOnSignals() as stop, reserve_domain_id() as lease:
        stop.raise_pending()
        env = lease.env()
        for i in range(args.graph_cycles):
            new = graph_cycle(
                env,
                args.out / f"graph{i:04d}",
                rng,
                args.max_delay,
                not args.before,
                args.record_script,
                args.from_ready,
            )
            outcomes += new
            _progress(i, "graph", outcomes, new)
        for i in range(args.orchestrator_cycles):
            new = orchestrator_cycle(env, args.out / f"orchestrator{i:04d}", rng, args.max_delay + 4.0)
            outcomes += new
            _progress(i, "orchestrator", outcomes, new)
    bad = [o for o in outcomes if o.bad]
    summary = {
        "process_cycles": len(outcomes),
        "by_process": dict(Counter(o.name for o in outcomes)),
        "bad_exits": len(bad),
        "segfaults": sum(o.code == -11 for o in outcomes),
        "bad_by_process": dict(Counter(o.name for o in bad)),
        "bad": [vars(o) for o in bad],
        "wall_s": round(time.monotonic() - started, 1),
        "seed": args.seed,
        "before": args.before,
        "from_ready": args.from_ready,
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps({k: v for k, v in summary.items() if k != "bad"}, indent=2))
    return 1 if bad else 0


def _progress(i: int, kind: str, outcomes: list, new: list) -> None:
    bad = sum(o.bad for o in outcomes)
    print(f"{kind} cycle {i + 1}: {len(outcomes)} process cycles, {bad} bad", file=sys.stderr, flush=True)
    for o in new:
        if o.bad:
            print(f"  bad: {o.name} {o.pattern} at {o.delay:.2f} s: {'; '.join(o.problems)}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
