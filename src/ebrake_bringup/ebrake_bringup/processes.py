"""Start ROS node executables as separate processes and stop them cleanly.

Executables are found the way ``ros2 run`` finds them: ``<prefix>/lib/<package>/<executable>``
with the prefix from the ament index. Each child gets its own process group so that
stopping it also stops anything it started, and a group of nodes is stopped as a whole
even when the code using it raises.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix

from ebrake_bringup.interrupts import STOP_SIGNALS, deferred

STOP_GRACE_S = 5.0
"""Wall seconds a node gets to exit after SIGINT before SIGTERM, then SIGKILL."""


def executable_path(package: str, executable: str) -> Path:
    """Path of a node executable as ``ros2 run <package> <executable>`` resolves it.

    Raises
    ------
    FileNotFoundError
        If the package is not in the ament index or has no such executable.
    """
    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise FileNotFoundError(f"package {package!r} not found in the ament index (is install/ sourced?)") from None
    path = prefix / "lib" / package / executable
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"no executable {executable!r} in {path.parent}")
    return path


def ros_arguments(
    node_name: str | None = None,
    params: Mapping[str, object] | None = None,
    params_file: str | os.PathLike[str] | None = None,
    use_sim_time: bool = True,
) -> list[str]:
    """``--ros-args`` list for a node: name remap, parameters file, then single parameters."""
    args = ["--ros-args"]
    if node_name:
        args += ["-r", f"__node:={node_name}"]
    if params_file:
        args += ["--params-file", str(params_file)]
    merged = {"use_sim_time": use_sim_time, **(params or {})}
    for key, value in merged.items():
        args += ["-p", f"{key}:={_param_literal(value)}"]
    return args


def _param_literal(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ",".join(_param_literal(v) for v in value) + "]"
    return str(value)


@dataclass
class NodeProcess:
    """One node executable running as a child process.

    Parameters
    ----------
    name : str
        Label used in messages (the node name).
    argv : list of str
        Full command line.
    env : dict
        Environment of the child.
    log_path : Path or None
        File receiving the child's stdout and stderr; None inherits ours.
    hold_stop_signals : bool
        Start the child with SIGINT, SIGTERM and SIGHUP blocked, for a program that unblocks them
        once it handles them (every ebrake node and the recorder: ``ebrake_common.ros.shutdown``). A stop
        sent during its imports then waits for it instead of ending it with a traceback; a program
        that never unblocks them could only be killed.
    """

    name: str
    argv: list[str]
    env: dict[str, str]
    log_path: Path | None = None
    hold_stop_signals: bool = False
    process: subprocess.Popen[bytes] | None = field(default=None, init=False)

    def start(self) -> NodeProcess:
        """Start the child in its own process group (a stop signal to us waits until it is tracked)."""
        with deferred():
            out = open(self.log_path, "wb") if self.log_path else None
            # The child inherits the signal mask of the thread that forks it.
            mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS) if self.hold_stop_signals else None
            try:
                self.process = subprocess.Popen(
                    self.argv,
                    env=self.env,
                    stdout=out,
                    stderr=subprocess.STDOUT if out else None,
                    start_new_session=True,
                )
            finally:
                if mask is not None:
                    signal.pthread_sigmask(signal.SIG_SETMASK, mask)
                if out:
                    out.close()
        return self

    def restarted(self, log_path: Path | None = None) -> NodeProcess:
        """A new, not yet started process with the same command line (and ``log_path`` if given)."""
        return NodeProcess(self.name, self.argv, self.env, log_path or self.log_path, self.hold_stop_signals)

    @property
    def returncode(self) -> int | None:
        """Exit status, or None while running."""
        return None if self.process is None else self.process.poll()

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the child to exit on its own; returns its exit status."""
        assert self.process is not None, "start() first"
        return self.process.wait(timeout)

    def stop(self, grace: float = STOP_GRACE_S) -> int | None:
        """Stop the child and its process group: SIGINT, then SIGTERM, then SIGKILL."""
        if self.process is None:
            return None
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.process.poll() is not None:
                break
            try:
                os.killpg(self.process.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.process.wait(grace)
            except subprocess.TimeoutExpired:
                continue
        code = self.process.wait()
        # Anything the child left behind in its group goes too.
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        return code

    def log_tail(self, lines: int = 30) -> str:
        """Last lines of the child's log, for error messages."""
        if not self.log_path or not self.log_path.exists():
            return ""
        return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])


def start_node(
    package: str,
    executable: str,
    env: Mapping[str, str],
    node_name: str | None = None,
    params: Mapping[str, object] | None = None,
    params_file: str | os.PathLike[str] | None = None,
    log_dir: Path | None = None,
    extra_args: Sequence[str] = (),
    use_sim_time: bool = True,
) -> NodeProcess:
    """Start ``ros2 run <package> <executable> --ros-args ...`` as a child process.

    ``use_sim_time`` false is for the simulator, the clock source, which refuses to start on sim time.
    """
    argv = [str(executable_path(package, executable)), *extra_args]
    argv += ros_arguments(node_name, params, params_file, use_sim_time)
    label = node_name or executable
    log_path = (log_dir / f"{label}.log") if log_dir else None
    return NodeProcess(label, argv, dict(env), log_path, hold_stop_signals=True).start()


class NodeGroup:
    """Several node processes stopped together, in reverse start order, whatever happens.

    Use as a context manager: leaving the block (normally, by an exception or Ctrl-C)
    stops every child.
    """

    def __init__(self, log_dir: Path | None = None) -> None:
        self.log_dir = log_dir
        self.nodes: list[NodeProcess] = []

    def add(self, node: NodeProcess) -> NodeProcess:
        """Track an already started node."""
        self.nodes.append(node)
        return node

    def start(self, package: str, executable: str, env: Mapping[str, str], **kwargs) -> NodeProcess:
        """:func:`start_node` with this group's log folder; the node is tracked."""
        return self.add(start_node(package, executable, env, log_dir=self.log_dir, **kwargs))

    def failed(self) -> list[NodeProcess]:
        """Children that exited with a non-zero status."""
        return [n for n in self.nodes if n.returncode not in (None, 0)]

    def stop_all(self) -> dict[str, int | None]:
        """Stop every child (a stop signal to us does not cut this short); returns exit status by node name."""
        with deferred():
            return {node.name: node.stop() for node in reversed(self.nodes)}

    def __enter__(self) -> NodeGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()


def wait_until(predicate, timeout: float, period: float = 0.02) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` wall seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period)
    return bool(predicate())
