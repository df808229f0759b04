"""Stop signals of a node process: a request to stop, never an exception, and a cleanup nothing interrupts.

rclpy's own handling (its default) has two races that can end nodes with tracebacks and
segfaults at shutdown (docs/faults.md, "Shutdown, signals, results and orchestration"). Its C
signal handler first calls Python's, which raises ``KeyboardInterrupt`` in the main thread at
once, and only then wakes a helper thread that triggers every registered guard condition and
shuts the contexts down. So the main thread
could already be destroying executors, wait sets and nodes (their guard conditions) while the
helper thread still walked the list of guard conditions (use after free: a segfault, or
``rcl_trigger_guard_condition() failed: guard condition implementation is invalid``), and a
second SIGINT raised ``KeyboardInterrupt`` inside ``destroy_node``. The exception could also
surface inside a pybind11 conversion (``take_message``) as ``RuntimeError: Unable to convert
call argument``.

:class:`StopSignals` replaces the exception by a note: the Python-level handler of SIGINT,
SIGTERM and SIGHUP records the signal and returns, and rclpy's handler, chained in front of it
by ``rclpy.init``, still shuts the context down, so the node's loops end through
``ExternalShutdownException`` or ``rclpy.ok()`` only after the helper thread has triggered the
guard conditions. :meth:`StopSignals.quiet` then uninstalls rclpy's handler, which joins the
helper thread, before anything is destroyed, and ignores later signals. Every node process's
``main()`` is :func:`run_node`, which does that in this order::

    signals = StopSignals().install()  # before rclpy.init
    rclpy.init(args=args)
    try:
        node = build(); roll(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signals.quiet()  # before any executor, wait set or node is destroyed
        node.destroy_node()
        rclpy.try_shutdown()

A parent that starts the node with these signals blocked (``ebrake_bringup.processes``) gets
them delivered at :meth:`StopSignals.install`, so a stop sent during the imports is honoured
without a ``KeyboardInterrupt`` traceback.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable
from types import FrameType
from typing import TypeVar

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import uninstall_signal_handlers

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""Signals that ask a node to stop: Ctrl-C, ``kill`` / ``ros2 launch``'s escalation, a closed terminal."""
STARTUP_EXIT = 2
"""Exit status of a node that refuses to start (bad parameter, file or model), after one ``fatal`` line."""
STARTUP_ERRORS: tuple[type[Exception], ...] = (ValueError, FileNotFoundError)
"""What a node raises for a bad parameter or file (``startup_parameters`` turns rclpy's errors into these)."""

N = TypeVar("N", bound=Node)


class StopSignals:
    """Record stop signals instead of raising, for a node process's ``main()``; see the module docstring."""

    def __init__(self) -> None:
        self.received: list[int] = []
        """Signal numbers received so far, in order."""

    @property
    def requested(self) -> bool:
        """True once any stop signal came."""
        return bool(self.received)

    def install(self) -> StopSignals:
        """Take over SIGINT, SIGTERM and SIGHUP (call before ``rclpy.init``) and unblock them.

        A signal that a parent blocked for the start-up and that is pending is delivered here.
        """
        for sig in STOP_SIGNALS:
            signal.signal(sig, self._note)
        sys.unraisablehook = self._unraisable
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
        return self

    def quiet(self) -> None:
        """Stop rclpy's signal handling (joins its helper thread), then ignore the stop signals.

        The process is ending: nothing may interrupt its cleanup, and Python's finalization resets
        every signal it handles to the default action, so a signal during the interpreter's exit
        (DDS teardown) would otherwise kill the process (status -2 or -15). Idempotent; call it
        before destroying executors, wait sets or nodes. A hung cleanup then takes SIGKILL.
        """
        uninstall_signal_handlers()
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)

    def _unraisable(self, info: sys.UnraisableHookArgs) -> None:
        # A stop can shut the context down while rclpy builds an object (an executor); that object's
        # finalizer then fails on the missing parts. After a stop that is one line, not a traceback.
        if not self.requested:
            sys.__unraisablehook__(info)
            return
        print(f"ignored while stopping: {info.exc_type.__name__} in {info.object!r}: {info.exc_value}", file=sys.stderr)

    def _note(self, signum: int, _frame: FrameType | None) -> None:
        self.received.append(signum)
        if signum == signal.SIGHUP:
            # rclpy handles SIGINT and SIGTERM only: a closed terminal stops the node the way SIGTERM does.
            signal.raise_signal(signal.SIGTERM)


def run_node(
    build: Callable[[], N],
    roll: Callable[[N], int | None],
    name: str,
    args: list[str] | None = None,
    startup_errors: tuple[type[Exception], ...] = STARTUP_ERRORS,
) -> int:
    """Run one node process from ``rclpy.init`` to shutdown; the body of every node's ``main()``.

    Parameters
    ----------
    build : callable
        Builds the node (declares and checks its parameters); called after ``rclpy.init``.
    roll : callable
        The node's loop; returns the exit status (None: 0). Ends when a stop signal shuts the
        context down, by ``ExternalShutdownException`` or by checking ``rclpy.ok()``. The executors
        and wait sets it uses belong to the node, which releases them in ``destroy_node``: run
        only once the stop signals are quiet (a local one would be freed before).
    name : str
        Node name for the ``[<name>] fatal: <reason>`` line of a refused start.
    args : list of str, optional
        Command line for ``rclpy.init`` (``--ros-args ...``).
    startup_errors : tuple of exception types
        What ``build`` or ``roll`` raise for a bad parameter, file or model: one line on stderr and
        ``STARTUP_EXIT``, no traceback.

    Returns
    -------
    int
        0 once a stop signal came (SIGINT, SIGTERM, SIGHUP, at any moment, twice included),
        else ``STARTUP_EXIT`` for a refused start, else what ``roll`` returned. Anything else
        raised without a stop signal propagates (a traceback and status 1).
    """
    signals = StopSignals().install()
    rclpy.init(args=args)
    node: N | None = None
    code = 0
    try:
        if not signals.requested:
            node = build()
            code = roll(node) or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except startup_errors as exc:
        # Nothing safe can run on a bad parameter or file: say exactly what, once.
        if not signals.requested:
            print(f"[{name}] fatal: {exc}", file=sys.stderr)
            code = STARTUP_EXIT
    except Exception:
        # An rcl call that fails because a stop signal shut the context down is the stop, not a fault.
        if not signals.requested:
            raise
    finally:
        signals.quiet()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0 if signals.requested else code
