"""Stop signals of the orchestrating commands: the first interrupts, later ones never cut the cleanup short."""

from __future__ import annotations

import os
import signal
import time

import pytest

from ebrake_bringup.interrupts import Interrupted, StopOnSignals, deferred


def _signal_self(sig: int) -> None:
    os.kill(os.getpid(), sig)
    time.sleep(0.05)  # the handler runs in the main thread at the next bytecode


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_the_first_stop_signal_raises_and_later_ones_are_only_noted(sig):
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        with StopOnSignals() as stop:
            with pytest.raises(Interrupted) as info:
                _signal_self(sig)
            assert info.value.signum == sig
            _signal_self(signal.SIGINT)  # the second Ctrl-C, during the cleanup: no exception
            assert stop.received == [sig, signal.SIGINT]
        assert signal.getsignal(sig) == signal.SIG_IGN  # the process is ending: no late kill
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def test_a_stop_inside_a_deferred_block_is_raised_after_it():
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    finished = False
    try:
        with StopOnSignals(), pytest.raises(Interrupted):
            with deferred():
                _signal_self(signal.SIGTERM)
                finished = True
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    assert finished
