"""Stop signals of the orchestrating commands: the first one interrupts, and nothing interrupts the cleanup.

``run_landing.py`` and the other scripts that start node processes hold a ROS_DOMAIN_ID and
children in their own sessions. Python's defaults (SIGTERM and SIGHUP kill at once, a second
Ctrl-C raises ``KeyboardInterrupt`` inside the cleanup) orphaned the nodes and released the domain
while they still ran. Under :class:`StopOnSignals` the first SIGINT, SIGTERM or SIGHUP raises
:class:`Interrupted` (a ``KeyboardInterrupt``, so every ``finally`` and ``with`` block stops the
nodes); later ones are only noted, and inside :func:`deferred` (starting a child, stopping the
group) even the first waits until the block is done, so a child is never left untracked.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""Signals that stop an orchestrating command: Ctrl-C, ``kill``, a closed terminal."""

EXIT_INTERRUPTED = 130
"""Exit status of an orchestrating command stopped by a signal (the shell's status of a Ctrl-C)."""


class Interrupted(KeyboardInterrupt):
    """A stop signal arrived.

    Parameters
    ----------
    signum : int
        The signal.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum = signum


class _State:
    depth = 0
    """Nesting depth of :func:`deferred` blocks."""
    pending: int | None = None
    """Signal that came inside a deferred block and is to be raised at its end."""
    received: list[int] = []
    """Every stop signal received while a :class:`StopOnSignals` is installed."""


@contextmanager
def deferred() -> Iterator[None]:
    """A block that a stop signal does not interrupt; the signal is raised as :class:`Interrupted` after it."""
    _State.depth += 1
    try:
        yield
    finally:
        _State.depth -= 1
    if _State.depth == 0 and _State.pending is not None:
        signum, _State.pending = _State.pending, None
        raise Interrupted(signum)


class StopOnSignals:
    """The handlers of a command's ``main()`` (main thread), for a ``with`` block; see the module docstring.

    Leaving the block ignores the stop signals for the rest of the process's (short) life.
    """

    def __enter__(self) -> StopOnSignals:
        _State.received = []
        _State.pending = None
        self._previous = {sig: signal.signal(sig, self._handle) for sig in STOP_SIGNALS}
        # A parent that started us with them blocked (NodeProcess.hold_stop_signals) gets them delivered
        # now; kept pending for raise_pending, since an exception here would skip __exit__.
        _State.depth += 1
        try:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
        finally:
            _State.depth -= 1
        return self

    def raise_pending(self) -> None:
        """Raise :class:`Interrupted` for a stop signal that came while it could not be raised (at the start)."""
        if _State.pending is not None:
            signum, _State.pending = _State.pending, None
            raise Interrupted(signum)

    def __exit__(self, *exc: object) -> None:
        # The command is ending: Python's finalization would reset the handlers to the default
        # action, and a late signal would turn a finished cleanup into a kill (status -15).
        for sig in self._previous:
            signal.signal(sig, signal.SIG_IGN)

    @property
    def received(self) -> list[int]:
        """Stop signals received so far."""
        return list(_State.received)

    @staticmethod
    def _handle(signum: int, _frame: FrameType | None) -> None:
        _State.received.append(signum)
        if len(_State.received) > 1:
            return
        if _State.depth:
            _State.pending = signum
            return
        raise Interrupted(signum)
