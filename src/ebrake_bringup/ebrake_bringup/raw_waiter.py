"""Wait on many raw subscriptions with one rcl wait set and take their messages in bulk, without an executor.

The recorder's hot path. An rclpy executor turn rebuilds its wait set over every entity of the
node and dispatches one callback per turn, too costly per message at the graph's message rate
(docs/recording.md, "Throughput"). Here one wait covers every
subscription and its QoS events, and each wake-up drains every subscription until it is empty,
so the per-message cost is one ``take_message`` and one tuple. The multi-subscription, raw
sibling of ``ebrake_common.ros.wait_set.SubscriptionWaiter``.
"""

from __future__ import annotations

import time

from rclpy.context import Context
from rclpy.event_handler import EventHandler
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription

Row = tuple[int, int, bytes]
"""One taken message: (key of its subscription, DDS reception time in ns since the Unix epoch, CDR bytes)."""


class RawSubscriptionWaiter:
    """Block on a changing set of raw subscriptions; take every message they hold as :data:`Row` tuples.

    Parameters
    ----------
    context : Context
        The context of the subscriptions' node.
    """

    def __init__(self, context: Context) -> None:
        self._context = context
        self._subscriptions: list[Subscription] = []
        self._keys: list[int] = []
        self._events: list[EventHandler] = []
        self._wait_set: _rclpy.WaitSet | None = None
        self.taken: list[int] = []
        """Messages taken so far from each subscription, in the order they were added."""

    def add(self, subscription: Subscription, key: int) -> None:
        """Wait on ``subscription`` too; its messages are taken as rows starting with ``key``.

        Raises
        ------
        ValueError
            If the subscription is not raw (its messages would be deserialized for nothing).
        """
        if not subscription.raw:
            raise ValueError(f"RawSubscriptionWaiter.add: {subscription.topic} must be a raw subscription")
        self._subscriptions.append(subscription)
        self._keys.append(key)
        self._events.extend(subscription.event_handlers)
        self.taken.append(0)
        # Sized once per change of the set, not per wait.
        self._wait_set = _rclpy.WaitSet(len(self._subscriptions), 0, 0, 0, 0, len(self._events), self._context.handle)

    def wait(self, timeout: float) -> None:
        """Wait up to ``timeout`` wall seconds (s) until a message or a QoS event is there; run the events' callbacks.

        Returns at once if data is already waiting; without any subscription it just sleeps.
        """
        wait_set = self._wait_set
        if wait_set is None:
            time.sleep(max(timeout, 0.0))
            return
        wait_set.clear_entities()
        for subscription in self._subscriptions:
            wait_set.add_subscription(subscription.handle)
        for event in self._events:
            event.add_to_wait_set(wait_set)
        wait_set.wait(max(int(timeout * 1e9), 0))
        for event in self._events:
            if event.is_ready(wait_set) and (data := event.take_data()) is not None:
                event.callback(data)

    def take_all(self, rows: list[Row]) -> int:
        """Append every message already received to ``rows``, draining each subscription; returns how many.

        The reception time is the one DDS stamped on arrival (what rosbag2 stores), or now where
        the middleware gives none.
        """
        append, now_ns, taken = rows.append, time.time_ns, self.taken
        before = len(rows)
        for index, (subscription, key) in enumerate(zip(self._subscriptions, self._keys, strict=True)):
            take, msg_type = subscription.handle.take_message, subscription.msg_type
            start = len(rows)
            while (message := take(msg_type, True)) is not None:
                append((key, message[1]["received_timestamp"] or now_ns(), message[0]))
            taken[index] += len(rows) - start
        return len(rows) - before
