"""Two sans-IO endpoints joined in memory (h11's ConnectionPair idea): no sockets, no sleeps.

Each endpoint is a Codec plus services with ``handle(frame, now_s) -> Output`` and, optionally,
``poll(now_s) -> Output``. ``send(side, output)`` encodes messages and queues them for the other side;
``pump(now_s)`` delivers queued bytes (dropping any message for which ``drop(name, msg)`` says True) and
feeds the services' replies back until nothing moves, collecting the events per side.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from link.codec import Codec
from link.service import Output


@dataclass
class Endpoint:
    codec: Codec
    services: list[Any]
    events: list[object] = field(default_factory=list)
    received: list[Any] = field(default_factory=list)  # every decoded frame, in order


class ConnectionPair:
    """Endpoints "a" and "b"; ``drop`` filters messages in flight (for loss and reordering tests)."""

    def __init__(self, a: Endpoint, b: Endpoint) -> None:
        self.sides = {"a": a, "b": b}
        self.queues: dict[str, list[tuple[str, Any]]] = {"a": [], "b": []}  # inbound per side
        self.drop: Callable[[str, Any], bool] = lambda to_side, msg: False

    @staticmethod
    def other(side: str) -> str:
        return "b" if side == "a" else "a"

    def send(self, side: str, out: Output) -> None:
        ep = self.sides[side]
        ep.events.extend(out.events)
        for msg in out.messages:
            self.queues[self.other(side)].append((msg.get_type(), ep.codec.encode(msg)))

    def pump(self, now_s: float, max_rounds: int = 1000) -> None:
        """Deliver everything in flight (and the replies it causes) at time now_s."""
        for _ in range(max_rounds):
            moved = False
            for side in ("a", "b"):
                inbound, self.queues[side] = self.queues[side], []
                ep = self.sides[side]
                for _name, data in inbound:
                    for frame in ep.codec.decode(data):
                        if self.drop(side, frame.msg):
                            continue
                        moved = True
                        ep.received.append(frame)
                        for svc in ep.services:
                            self.send(side, svc.handle(frame, now_s))
            if not moved:
                return
        raise AssertionError("messages kept bouncing between the endpoints")

    def poll(self, now_s: float) -> None:
        """Run every service's timers at now_s, then deliver what they sent."""
        for side, ep in self.sides.items():
            for svc in ep.services:
                if hasattr(svc, "poll"):
                    self.send(side, svc.poll(now_s))
        self.pump(now_s)
