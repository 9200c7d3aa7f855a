"""A ``udpin://`` link of ``sim-vehicle`` learns a peer only from a frame it accepted (docs/security.md "Other ways
in"): garbage, or with a key an unsigned frame, from some source address draws no telemetry to that address (a
forged source would make the vehicle a reflector); a frame the vehicle accepts does. Loopback only, free ports,
bounded waits; the vehicle is stopped by the fixture."""

from __future__ import annotations

import contextlib
import hashlib
import socket
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from link.codec import Codec
from link.dialect import mav
from link.signing_session import SigningSession
from tests.interop.conftest import free_port

pytestmark = pytest.mark.timeout(90)
PASSPHRASE = "udpin peers"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()
QUIET_S = 1.5  # the vehicle streams ~200 frames/s of simulation time at --speed 4: a learned peer hears it at once


@contextlib.contextmanager
def udp_socket() -> Iterator[socket.socket]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    try:
        yield s
    finally:
        s.close()


def first_datagram(s: socket.socket, timeout_s: float) -> bytes | None:
    s.settimeout(0.2)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            return s.recv(65535)
        except TimeoutError:
            continue
    return None


def heartbeat() -> mav.MAVLink_heartbeat_message:
    return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


@pytest.mark.parametrize("keyed", [True, False], ids=["with a key", "without a key"])
def test_udpin_streams_only_to_a_source_whose_frame_was_accepted(vehicle_process: Callable[..., Any],
                                                                  keyed: bool) -> None:
    q = free_port()
    with udp_socket() as watch, udp_socket() as stranger:
        extra = ["--out", f"udpin://127.0.0.1:{q}"] + (["--signing-passphrase", PASSPHRASE] if keyed else [])
        vp = vehicle_process(*extra, port=watch.getsockname()[1])
        assert first_datagram(watch, 30.0) is not None, vp.log()  # up (its udpout link streams)
        target = ("127.0.0.1", q)
        stranger.sendto(b"\xfd\x09 not a frame", target)
        if keyed:
            stranger.sendto(Codec(sysid=255, compid=190).encode(heartbeat()), target)  # unsigned: refused
        assert first_datagram(stranger, QUIET_S) is None, "the vehicle streamed to a source it refused"
        codec = Codec(sysid=255, compid=190,
                      signing=SigningSession(KEY, clock=time.time) if keyed else None)
        stranger.sendto(codec.encode(heartbeat()), target)
        data = first_datagram(stranger, 10.0)
        assert data is not None, vp.log()
        assert bool(data[2] & 1) is keyed  # signed when the vehicle has a key
