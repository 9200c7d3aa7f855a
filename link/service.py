"""What every sans-IO protocol service returns: messages to send and events for the application.

A service (command, mission, param, FTP, ...) never touches a socket or a clock. It is fed decoded
frames with ``handle(frame, now_s)`` and woken with ``poll(now_s)`` for its timers, and both return an
``Output``. The caller encodes ``messages`` with its ``Codec`` and sends them on every link; events are
frozen dataclasses defined next to each service.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from link.dialect import MAVLinkMessage


@dataclass
class Output:
    """Messages to send (in order) and events for the application."""

    messages: list[MAVLinkMessage] = field(default_factory=list)
    events: list[object] = field(default_factory=list)

    def extend(self, other: Output) -> Output:
        self.messages.extend(other.messages)
        self.events.extend(other.events)
        return self


def addressed_to_us(target_system: int, target_component: int, sysid: int, compid: int) -> bool:
    """MAVLink addressing: 0 is a broadcast for either field."""
    return target_system in (0, sysid) and target_component in (0, compid)
