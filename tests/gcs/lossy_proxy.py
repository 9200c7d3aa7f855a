"""A UDP proxy between a real ``sim-vehicle`` and a client on 127.0.0.1 that drops a fixed pattern of the
vehicle's datagrams and counts what it dropped: the ground truth of the link-figure tests."""

from __future__ import annotations

import select
import socket
import threading
from collections import Counter
from collections.abc import Callable

from link.codec import Codec


class DropProxy:
    """UDP proxy vehicle <-> client on 127.0.0.1. While ``paused`` the vehicle's datagrams are discarded
    unseen (not counted: the client never knew them); otherwise datagram number k (0, 1, ... counted from the
    first one not paused) is dropped when ``drop(k)``, else forwarded. Per component of system 1 it counts the
    frames it dropped and forwarded, and the frames lost before it (sequence gaps it saw itself, by the plain
    8-bit rule: the vehicle's frames reach the proxy one by one, so no gap there is a whole wrap)."""

    def __init__(self, client_port: int, drop: Callable[[int], bool], *, paused: bool = False) -> None:
        self.a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the vehicle sends here
        self.a.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.a.bind(("127.0.0.1", 0))
        self.b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # to and from the client
        self.b.bind(("127.0.0.1", 0))
        self.port = self.a.getsockname()[1]
        self.client = ("127.0.0.1", client_port)
        self.drop = drop
        self.paused = paused
        self.datagrams = 0
        self.dropped_by: Counter[int] = Counter()
        self.forwarded_by: Counter[int] = Counter()
        self.upstream_by: Counter[int] = Counter()
        self.log: list[tuple[int, int, bool, bytes]] = []  # (compid, seq, forwarded, frame bytes) of system 1
        self._codec = Codec(sysid=254, compid=1)
        self._last_seq: dict[int, int] = {}
        self._vehicle: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def dropped(self) -> int:
        return sum(self.dropped_by.values())

    @property
    def forwarded(self) -> int:
        return sum(self.forwarded_by.values())

    @property
    def upstream_lost(self) -> int:
        return sum(self.upstream_by.values())

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.a, self.b], [], [], 0.05)
            for s in ready:
                data, addr = s.recvfrom(65535)
                if s is self.b:
                    if self._vehicle is not None:
                        self.a.sendto(data, self._vehicle)
                    continue
                self._vehicle = addr
                if self.paused:
                    self._last_seq.clear()
                    continue
                frames = [f for f in self._codec.decode_datagram(data) if f.src_system == 1]
                for f in frames:
                    last = self._last_seq.get(f.src_component)
                    d = None if last is None else (f.seq - last) % 256
                    if d is not None and 1 < d <= 128:
                        self.upstream_by[f.src_component] += d - 1
                    self._last_seq[f.src_component] = f.seq
                k = self.datagrams
                self.datagrams += 1
                into = self.dropped_by if self.drop(k) else self.forwarded_by
                for f in frames:
                    into[f.src_component] += 1
                    self.log.append((f.src_component, f.seq, into is self.forwarded_by, f.raw))
                if into is self.forwarded_by:
                    self.b.sendto(data, self.client)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.a.close()
        self.b.close()
