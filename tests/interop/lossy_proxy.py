"""A UDP proxy on 127.0.0.1 that drops datagrams each way, between ``sim-vehicle`` and one ground station.

The vehicle sends to ``vehicle_port`` (``--out udpout://127.0.0.1:<vehicle_port>``); the proxy forwards
to the client listening on ``client_port`` (``udpin://127.0.0.1:<client_port>``) and sends the client's
replies back to the address the vehicle sends from. Each direction has its own ``Drop`` rule:

* ``RandomDrop(p, seed)``: each datagram is lost with probability ``p`` from a seeded RNG (bench trials);
* ``PatternDrop("....x")``: a fixed, repeating pattern (``x`` = drop), so a test cannot fail by chance.
  With ``only`` (message names), the pattern counts only datagrams carrying one of those messages and
  lets every other datagram through: "drop every 5th mission datagram" whatever the telemetry around it;
* ``PredicateDrop(fn)``: drops the datagrams for which ``fn(message_names)`` is True (scripted failures).

Runs on a thread of its own (sync and asyncio clients alike); ``stop()`` ends it; use it as a context manager.
"""

from __future__ import annotations

import random
import selectors
import socket
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

_NAME = {msg_id: cls.msgname for msg_id, cls in mavlink.mavlink_map.items()}


def message_names(datagram: bytes) -> list[str]:
    """The MAVLink 1/2 message names in one datagram (several frames when the sender packs them)."""
    names, i = [], 0
    while i + 8 <= len(datagram):
        stx, length = datagram[i], datagram[i + 1]
        if stx == 0xFD and i + 10 <= len(datagram):
            msg_id = int.from_bytes(datagram[i + 7:i + 10], "little")
            size = 12 + length + (13 if datagram[i + 2] & 1 else 0)
        elif stx == 0xFE:
            msg_id, size = datagram[i + 5], 8 + length
        else:
            i += 1
            continue
        names.append(_NAME.get(msg_id, f"#{msg_id}"))
        i += size
    return names


class Drop:
    """Decides, per datagram, whether it is lost."""

    def __call__(self, datagram: bytes) -> bool:
        raise NotImplementedError


class NoDrop(Drop):
    def __call__(self, datagram: bytes) -> bool:
        return False


class RandomDrop(Drop):
    def __init__(self, p: float, seed: int) -> None:
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"p must be in [0, 1], got {p!r}")
        self.p, self._rng = p, random.Random(seed)

    def __call__(self, datagram: bytes) -> bool:
        return self._rng.random() < self.p


class PatternDrop(Drop):
    def __init__(self, pattern: str, only: Iterable[str] | None = None) -> None:
        if not pattern or set(pattern) - {".", "x"}:
            raise ValueError(f"pattern must be '.' (pass) and 'x' (drop), got {pattern!r}")
        self.pattern, self.only, self._n = pattern, frozenset(only) if only else None, 0

    def __call__(self, datagram: bytes) -> bool:
        if self.only is not None and not self.only.intersection(message_names(datagram)):
            return False
        drop = self.pattern[self._n % len(self.pattern)] == "x"
        self._n += 1
        return drop


class PredicateDrop(Drop):
    def __init__(self, fn: Callable[[list[str]], bool]) -> None:
        self.fn = fn

    def __call__(self, datagram: bytes) -> bool:
        return self.fn(message_names(datagram))


@dataclass
class Counts:
    forwarded: int = 0
    dropped: int = 0
    dropped_names: dict[str, int] = field(default_factory=dict)


class LossyProxy:
    """``LossyProxy(client_port, to_client=..., to_vehicle=...)``; ``vehicle_port`` is chosen (port 0)."""

    def __init__(self, client_port: int, *, to_client: Drop | None = None, to_vehicle: Drop | None = None,
                 tap: Callable[[str, bytes], None] | None = None) -> None:
        """``tap(direction, datagram)`` sees every forwarded datagram (on the proxy's thread)."""
        self.tap = tap
        self.client_addr = ("127.0.0.1", client_port)
        self.to_client, self.to_vehicle = to_client or NoDrop(), to_vehicle or NoDrop()
        self.counts = {"to_client": Counts(), "to_vehicle": Counts()}
        self._vside = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._vside.bind(("127.0.0.1", 0))
        self._cside = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._cside.bind(("127.0.0.1", 0))
        for s in (self._vside, self._cside):
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
            s.setblocking(False)
        self.vehicle_port = int(self._vside.getsockname()[1])
        self._vehicle_addr: tuple[str, int] | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lossy-proxy", daemon=True)
        self._thread.start()

    def set_drops(self, *, to_client: Drop | None = None, to_vehicle: Drop | None = None) -> None:
        with self._lock:
            if to_client is not None:
                self.to_client = to_client
            if to_vehicle is not None:
                self.to_vehicle = to_vehicle

    def _forward(self, data: bytes, out: socket.socket, addr: tuple[str, int] | None, key: str) -> None:
        with self._lock:
            drop = (self.to_client if key == "to_client" else self.to_vehicle)(data)
        c = self.counts[key]
        if drop:
            c.dropped += 1
            for name in message_names(data):
                c.dropped_names[name] = c.dropped_names.get(name, 0) + 1
        elif addr is not None:
            c.forwarded += 1
            if self.tap is not None:
                self.tap(key, data)
            try:
                out.sendto(data, addr)
            except OSError:  # the client is not listening yet: as lost as a dropped datagram
                pass

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._vside, selectors.EVENT_READ, "from_vehicle")
        sel.register(self._cside, selectors.EVENT_READ, "from_client")
        try:
            while not self._stop.is_set():
                for key, _ in sel.select(timeout=0.1):
                    sock = key.fileobj
                    for _ in range(256):
                        try:
                            data, addr = sock.recvfrom(65535)  # type: ignore[union-attr]
                        except (BlockingIOError, InterruptedError):
                            break
                        except OSError:
                            break
                        if key.data == "from_vehicle":
                            self._vehicle_addr = addr
                            self._forward(data, self._cside, self.client_addr, "to_client")
                        else:
                            self._forward(data, self._vside, self._vehicle_addr, "to_vehicle")
        finally:
            sel.close()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._vside.close()
        self._cside.close()

    def __enter__(self) -> LossyProxy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
