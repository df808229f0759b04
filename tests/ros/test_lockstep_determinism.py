"""Lockstep is a function of (scenario, parameters, seed), whatever the load; a stalled graph fails loudly.

The graph runs while a node is stopped (SIGSTOP) for longer than any wall-time bound the nodes used to
apply in lockstep, and while a busy process competes for the CPU; its result must equal the in-process
loop to the last bit (same run, same machine). A node stopped for longer than the stall timeout fails
the run, and the failure names that node.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from ebrake_bringup.bag_result import result_from_bag
from ebrake_bringup.closed_loop import run_closed_loop
from ebrake_bringup.graph_run import GraphRunConfig, NodeFailedError
from ebrake_bringup.node_actions import Action, Actions
from ebrake_bringup.orchestrator import run_graph
from ebrake_common.aircraft import load_aircraft
from ebrake_controller.parameters import load_controller_config
from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor
from ebrake_sim.plant import LandingConfig

SCENARIO, SEED, TOUCHDOWN = "Dry", 4, 30.0
"""A short roll (2.6 s of sim time) that regulates on the estimates."""
PAUSE_AT, PAUSE_S = 0.3, 1.5
"""Sim time at which a node is stopped, s, and for how long, wall s: longer than the old lockstep bounds (the
controller's 0.25 s input_wait, the simulator's 0.5 s lockstep_timeout), well below the stall timeouts."""


STARTUP_TIMEOUT = 120.0
"""Wall bound of each connection at start-up, s: generous, the machine these tests run on may be loaded."""


class BusyCpu:
    """A graph hook that starts a process spinning on one core once the roll is under way, and stops it at the end."""

    def __init__(self) -> None:
        self.proc: subprocess.Popen | None = None

    def poll(self, run) -> None:
        if self.proc is None and run.statuses:
            self.proc = subprocess.Popen([sys.executable, "-c", "while True: pass"])

    def finish(self, run) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait(timeout=10)


def _in_process():
    pipeline = EstimatorPipeline(load_predictor(), load_aircraft())
    config = LandingConfig(touchdown_speed=TOUCHDOWN)
    return run_closed_loop(SCENARIO, load_controller_config(policy="mlp"), pipeline, landing_config=config, seed=SEED)


@pytest.mark.parametrize("paused", ["estimator", "controller"])
def test_stopped_node_and_busy_cpu_leave_the_result_bit_equal_to_in_process(tmp_path, paused):
    actions, busy = Actions([Action(PAUSE_AT, "pause", paused, duration=PAUSE_S)]), BusyCpu()
    run = run_graph(
        GraphRunConfig(
            scenario=SCENARIO,
            out_dir=tmp_path,
            policy="mlp",
            seed=SEED,
            sim_params={"touchdown_speed": TOUCHDOWN, "start_timeout": STARTUP_TIMEOUT},
            startup_timeout=STARTUP_TIMEOUT,
            hooks=(actions, busy),
        )
    )
    assert busy.proc is not None, "no competing load during the roll"
    assert actions.actions[0].result.get("resumed_sim_time") is not None, "the node was never stopped and resumed"
    assert run.final_status.missed_steps == 0
    graph = result_from_bag(run.bag, "mlp", SCENARIO, SEED)
    local = _in_process()
    assert graph.landing.stopping_distance == local.landing.stopping_distance
    assert graph.landing.stopping_time == local.landing.stopping_time
    # Every recorded applied command, bit for bit (the graph's controller also answers the final state, which nothing
    # applies; the recorder can miss the first commands while its reader matches the new publisher).
    got, want = graph.landing.command[:-1], local.landing.command[:-1]
    recorded = ~np.isnan(got).any(axis=1)
    assert recorded.mean() > 0.95, f"only {recorded.sum()} of {len(recorded)} commands recorded"
    assert np.array_equal(got[recorded], want[recorded])


CONTROLLER_STALL_S = 5.0
"""The controller's stall timeout in the naming test, wall s: above the 1-3 s for which Fast DDS's shared-memory
transport freezes the writers to a process stopped inside its port lock (0.2-1 % of stops, measured by
scripts/check_stop_coupling.py; docs/faults.md), so that the stopped node, not its frozen publisher, is named."""


def test_node_stopped_past_the_stall_timeout_fails_the_run_naming_it(tmp_path):
    actions = Actions([Action(PAUSE_AT, "pause", "estimator", duration=60.0)])
    config = GraphRunConfig(
        scenario=SCENARIO,
        out_dir=tmp_path,
        policy="mlp",
        seed=SEED,
        sim_params={
            "touchdown_speed": TOUCHDOWN,
            "stall_timeout": 3 * CONTROLLER_STALL_S,
            "start_timeout": STARTUP_TIMEOUT,
        },
        controller_params={"stall_timeout": CONTROLLER_STALL_S},
        startup_timeout=STARTUP_TIMEOUT,
        hooks=(actions,),
    )
    with pytest.raises(NodeFailedError) as info:
        run_graph(config)
    assert info.value.node == "estimator", str(info.value)
    assert "stalled" in str(info.value) and "/friction_estimate" in str(info.value)
