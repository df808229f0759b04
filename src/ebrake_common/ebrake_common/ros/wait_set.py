"""Wait on a few subscriptions without a full executor turn (for the lockstep hot loops).

An rclpy executor turn rebuilds its wait set over every entity of the node, parameter
services included, which at 1 kHz lockstep alone eats the step budget (docs/sim.md,
"The node"). So the nodes' roll loops wait on their data subscriptions (and the SIGINT guard
condition) directly, the mechanism of ``rclpy.wait_for_message``, and give the executor a
turn only now and then for parameter services and graph events.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerGuardCondition
from rclpy.subscription import Subscription


class SubscriptionWaiter:
    """Block on a fixed set of subscriptions and dispatch what arrives to their callbacks.

    Parameters
    ----------
    node : Node
        The node owning the subscriptions.
    subscriptions : sequence of Subscription
        Subscriptions to wait on; each message taken is passed to the subscription's own callback.
    """

    def __init__(self, node: Node, subscriptions: Sequence[Subscription]) -> None:
        self._context = node.context
        self._subs = list(subscriptions)
        self._callbacks: list[Callable] = [sub.callback for sub in self._subs]
        self._wait_set = _rclpy.WaitSet(len(self._subs), 1, 0, 0, 0, 0, node.context.handle)
        self._sigint = SignalHandlerGuardCondition(node.context)

    def take_all(self) -> int:
        """Dispatch every message already received, without waiting; returns how many."""
        taken_count = 0
        for sub, callback in zip(self._subs, self._callbacks, strict=True):
            while (taken := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                callback(taken[0])
                taken_count += 1
        return taken_count

    def poll(self) -> int:
        """Dispatch every message already received, without waiting; returns how many.

        Raises
        ------
        ExternalShutdownException
            If the context was shut down (SIGINT).
        """
        if not self._context.ok():
            raise ExternalShutdownException()
        return self.take_all()

    def spin_once(self, timeout: float) -> int:
        """Wait up to ``timeout`` wall seconds for data, then dispatch all of it; returns how many messages.

        Raises
        ------
        ExternalShutdownException
            If the context was shut down (SIGINT) while waiting.
        """
        wait_set = self._wait_set
        wait_set.clear_entities()
        for sub in self._subs:
            wait_set.add_subscription(sub.handle)
        wait_set.add_guard_condition(self._sigint.handle)
        wait_set.wait(max(int(timeout * 1e9), 0))
        if not self._context.ok():
            raise ExternalShutdownException()
        return self.take_all()

    def destroy(self) -> None:
        """Release the wait set and the SIGINT guard condition, before the node and its context go.

        Left to the garbage collector, they would be finalized in any order during interpreter
        shutdown, after the context, while rclpy's signal handler may still trigger the guard
        condition (a second signal arrives while a node exits).
        """
        self._wait_set.clear_entities()
        self._wait_set.destroy_when_not_in_use()
        self._sigint.destroy()
