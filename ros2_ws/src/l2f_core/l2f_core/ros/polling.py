"""Subscriptions whose owner takes the messages when it needs them; no executor waits on them.

rclpy's single-threaded executor wakes for each message of every subscription it spins,
and each wake-up rebuilds its wait set over all the entities of its nodes, in Python:
hundreds of microseconds per message in a node of many topics. Some readers need only the
newest sample at their own pace (a CA-MPC node reads its odometry, 40 Hz, at its 10 Hz
cycle; the simulator applies setpoints at its steps) or a batch now and then (the bag
recorder). Their subscriptions go into a :class:`PolledGroup`, which the executor leaves
out of its wait set, and the owner calls :func:`take_all`. The callback given to such a
subscription must still handle a message: an executor that ignores callback groups (rclpy's
experimental events executor) delivers through it.
"""

from __future__ import annotations

from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle


class PolledGroup(CallbackGroup):
    """A callback group whose entities no rclpy executor waits on or runs."""

    def can_execute(self, entity) -> bool:
        """Never: the owner takes the messages itself (:func:`take_all`)."""
        return False

    def beginning_execution(self, entity) -> bool:
        """Never."""
        return False

    def ending_execution(self, entity) -> None:
        """Nothing to release."""


def take_all(subscription) -> list[tuple[object, dict]]:
    """Every message ``subscription``'s reader holds, oldest first, with its message info.

    A message is the deserialised message, or bytes for a ``raw`` subscription; the info
    dict has the middleware's ``source_timestamp`` and ``received_timestamp`` [ns]. A
    destroyed subscription holds nothing.
    """
    taken = []
    try:
        with subscription.handle:
            take = subscription.handle.take_message
            while (got := take(subscription.msg_type, subscription.raw)) is not None:
                taken.append(got)
    except InvalidHandle:
        pass
    return taken


def with_held(subscription, first) -> list:
    """``first`` (the message an executor just delivered) and every one held behind it.

    rclpy's executors take one message per subscription per wait, and a wait of a busy
    host lasts tens of milliseconds: on a shared topic (the proposals and outcomes of
    every UAS) a callback then falls further behind with every message queued ahead of
    its own. The callback takes the rest itself, oldest first (:func:`take_all`,
    messages only): in 16-UAS circle swaps (``./l2f sim circle_swap --set n=16 --compose
    --uas-per-host 8``) the CA-MPC nodes doing so time out in no exchange, against 2-8 a
    run without it. The look-ahead hub takes its messages so too, into a table of the
    newest per UAS (see its module).
    """
    return [first, *(m for m, _ in take_all(subscription))]
