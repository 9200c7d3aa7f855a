"""Which ground station's HEARTBEAT keeps the GCS-loss failsafe quiet (docs/security.md "The GCS-loss failsafe").

PX4 counts a HEARTBEAT of type MAV_TYPE_GCS from any system on any link (its commander's data-link check), and takes
HEARTBEAT unsigned even with a key (docs/px4-sitl.md "Signing"). With a key we drop unsigned heartbeats like any other
frame (``link.codec``), and narrow the rule further: once a ground station *holds
control* — it was the last to change the flight (a command the vehicle accepted other than a request for data, a
mission upload, an offboard set-point) — only that station's own (sysid, compid) HEARTBEAT counts. So another
station, or anyone spoofing a second sysid's HEARTBEAT on the network, cannot keep a vehicle whose pilot's link is
gone from holding and landing. Before any station holds control, or while the holder has never sent a HEARTBEAT of
its own (a script without one), any GCS HEARTBEAT counts, as in PX4.

Without a signing key, the holder's own (sysid, compid) can still be spoofed, and so can any command: only signing
makes the rule hold against someone on the same network (docs/security.md).
"""

from __future__ import annotations

#: (sysid, compid) of ground stations whose HEARTBEATs are remembered at most; the oldest is forgotten first, so
#: a flood of spoofed identities costs no memory (and can never evict the holder, which is kept aside).
MAX_STATIONS = 16


class GcsControl:
    """The ground stations' HEARTBEAT times (wall s) and the one that holds control."""

    def __init__(self) -> None:
        self.holder: tuple[int, int] | None = None
        self._holder_hb_s: float | None = None
        self._others: dict[tuple[int, int], float] = {}  # newest last

    def heartbeat(self, src: tuple[int, int], wall_s: float) -> None:
        """A HEARTBEAT of type GCS from ``src``."""
        if src == self.holder:
            self._holder_hb_s = wall_s
            return
        self._others.pop(src, None)
        self._others[src] = wall_s
        while len(self._others) > MAX_STATIONS:
            del self._others[next(iter(self._others))]

    def took_control(self, src: tuple[int, int]) -> None:
        """``src`` changed the flight: from now on its HEARTBEAT is the one that counts (if it sends one)."""
        if src == self.holder:
            return
        if self.holder is not None and self._holder_hb_s is not None:
            self._others[self.holder] = self._holder_hb_s
        self.holder = src
        self._holder_hb_s = self._others.pop(src, None)

    @property
    def last_heartbeat_wall_s(self) -> float | None:
        """The time the failsafe watches: the holder's newest HEARTBEAT, else any station's; None if none yet."""
        if self._holder_hb_s is not None:
            return self._holder_hb_s
        return max(self._others.values()) if self._others else None
