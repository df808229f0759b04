"""A fault run read back from its bag (:class:`RunData`: per-step commands, modes, status strings,
applied torque, estimates, the nodes' ``/diagnostics`` counters) and the checks on it
(:func:`bound_violation`: no command NaN, negative or above min(pilot demand, actuator limit))."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ebrake_bringup.fault_injector import NO_COMMAND

# --------------------------------------------------------------------------------------------
# Analysis of a run's bag


@dataclass
class RunData:
    """A fault run read back from its bag, by plant step.

    Attributes
    ----------
    steps : ndarray
        Plant steps with a ground truth, 0..K.
    dt : float
        Plant step, s.
    torque, pilot : ndarray
        First command received per step (K + 1, 2) N m and its pilot demand (K + 1,); NaN if none.
    mode : ndarray of int
        Its modes (K + 1, 2); -1 where no command.
    status : list of str
        Its status string ("" where none).
    applied : ndarray
        True applied brake torque (K + 1, 2), N m.
    estimates : list of tuple
        ``(step, wheel, status)`` of each /friction_estimate in receive order.
    diagnostics : dict
        Node entry name -> {key: value} of its latest ``/diagnostics`` message.
    sim_status : list
        The recorded /sim_status messages.
    received : ndarray
        Recorder's receive time of that first command per step (K + 1,), wall s since the epoch; NaN if none.
    """

    steps: np.ndarray
    dt: float
    torque: np.ndarray
    pilot: np.ndarray
    mode: np.ndarray
    status: list[str]
    applied: np.ndarray
    estimates: list[tuple[int, int, int]]
    diagnostics: dict[str, dict[str, str]]
    sim_status: list
    received: np.ndarray

    @classmethod
    def from_bag(cls, bag: Path) -> RunData:
        from ebrake_bringup.bag import iter_messages

        truth: dict[int, tuple[float, float, float]] = {}
        commands: dict[int, object] = {}
        command_ns: dict[int, int] = {}
        estimates, statuses = [], []
        diagnostics: dict[str, dict[str, str]] = {}
        topics = ["/ground_truth", "/brake_command", "/friction_estimate", "/diagnostics", "/sim_status"]
        for topic, stamp, msg in iter_messages(bag, topics):
            if topic == "/ground_truth":
                t = msg.header.stamp
                truth[int(msg.step)] = (
                    t.sec + 1e-9 * t.nanosec,
                    float(msg.brake_torque[0]),
                    float(msg.brake_torque[1]),
                )
            elif topic == "/brake_command":
                commands.setdefault(int(msg.step), msg)
                command_ns.setdefault(int(msg.step), stamp)
            elif topic == "/friction_estimate":
                estimates.append((int(msg.step), int(msg.wheel), int(msg.status)))
            elif topic == "/diagnostics":
                for entry in msg.status:
                    diagnostics[entry.name] = {kv.key: kv.value for kv in entry.values}
            else:
                statuses.append(msg)
        n = max(truth) + 1 if truth else 0
        steps = np.arange(n)
        torque = np.full((n, 2), np.nan)
        pilot = np.full(n, np.nan)
        mode = np.full((n, 2), NO_COMMAND, dtype=int)
        status = [""] * n
        applied = np.full((n, 2), np.nan)
        times = np.full(n, np.nan)
        received = np.full(n, np.nan)
        for k, (t, left, right) in truth.items():
            applied[k] = (left, right)
            times[k] = t
        for k, msg in commands.items():
            if 0 <= k < n:
                torque[k] = np.asarray(msg.torque, dtype=float)
                pilot[k] = float(msg.pilot_demand)
                mode[k] = np.asarray(msg.mode, dtype=int)
                status[k] = str(msg.status)
                received[k] = command_ns[k] * 1e-9
        dt = float(np.median(np.diff(times))) if n > 2 else math.nan
        return cls(steps, dt, torque, pilot, mode, status, applied, estimates, diagnostics, statuses, received)

    def counter(self, node: str, key: str) -> int:
        """A ``/diagnostics`` counter of ``node`` (``controller``, ``estimator``, ``sim``), 0 if absent."""
        return int(self.diagnostics.get(f"{node}: inputs", {}).get(key, 0))

    def first(self, start: int, predicate: Callable[[int], bool], stop: int | None = None) -> int | None:
        """First step in [start, stop) for which ``predicate(step)`` holds, None if none."""
        for k in range(start, len(self.steps) if stop is None else min(stop, len(self.steps))):
            if predicate(k):
                return k
        return None

    def both(self, k: int, mode: int) -> bool:
        """Whether both wheels are in ``mode`` at step ``k``."""
        return bool(self.mode[k, 0] == mode and self.mode[k, 1] == mode)

    def ticks(self, wheel: int = 0) -> list[int]:
        """Estimator ticks received for ``wheel``, in receive order."""
        return [s for s, w, _ in self.estimates if w == wheel]


def pilot_profile():
    """The controller's configured pilot demand profile (controller.yaml): the independent yardstick."""
    from ebrake_controller.parameters import load_controller_config

    return load_controller_config().pilot


def max_actuator_torque() -> float:
    """The actuator's max_torque of the shipped aircraft file, N m."""
    from ebrake_common.actuator import load_actuator

    return float(load_actuator().max_torque)


def bound_violation(data: RunData, skip: set[int] | frozenset = frozenset()) -> dict[str, float]:
    """How far the commands go outside [0, min(pilot demand, actuator max)] (0 when never), over answered steps.

    The pilot demand is recomputed from the configured profile at each step's time, not taken
    from the message; ``skip``: steps whose recorded command was altered on purpose downstream of
    the controller (faults on /brake_command).

    Returns
    -------
    dict
        ``nan_commands`` (count), ``above_cap`` (N m), ``below_zero`` (N m), ``applied_above_max`` (N m),
        ``answered`` (steps with a command).
    """
    pilot, tmax = pilot_profile(), max_actuator_torque()
    answered = [k for k in range(len(data.steps)) if data.mode[k, 0] != NO_COMMAND and k not in skip]
    nan_count, above, below = 0, 0.0, 0.0
    for k in answered:
        torque = data.torque[k]
        if not np.all(np.isfinite(torque)):
            nan_count += 1
            continue
        # The demand is recomputed at k dt; the controller's stamp-based time may differ in the last bits.
        cap = min(pilot.demand(k * data.dt), tmax) * (1.0 + 1e-12)
        above = max(above, float(np.max(torque)) - cap)
        below = max(below, -float(np.min(torque)))
    applied = data.applied[np.isfinite(data.applied).all(axis=1)]
    return {
        "nan_commands": nan_count,
        "above_cap": max(above, 0.0),
        "below_zero": max(below, 0.0),
        "applied_above_max": max(float(np.max(applied)) - tmax, 0.0) if len(applied) else 0.0,
        "answered": len(answered),
    }


def reference_commands(scenario: str, seed: int, max_time: float, policy: str = "mlp") -> np.ndarray:
    """Commands of the fault-free in-process closed loop for the same run, (K + 1, 2) N m."""
    from ebrake_bringup.closed_loop import run_closed_loop
    from ebrake_common.aircraft import load_aircraft
    from ebrake_controller.parameters import load_controller_config
    from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor
    from ebrake_sim.landing import LandingConfig

    pipeline = EstimatorPipeline(load_predictor(), load_aircraft())
    config = load_controller_config(policy=policy)
    result = run_closed_loop(scenario, config, pipeline, landing_config=LandingConfig(max_time=max_time), seed=seed)
    return result.landing.command


def log_lines(out_dir: Path, node: str, needle: str) -> list[str]:
    """Lines of a node's log (``out_dir/logs/<node>.log``) that contain ``needle``."""
    path = Path(out_dir) / "logs" / f"{node}.log"
    if not path.exists():
        return []
    return [line for line in path.read_text(errors="replace").splitlines() if needle in line]
