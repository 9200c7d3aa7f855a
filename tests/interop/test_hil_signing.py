"""Signing through the two-process HIL loop over a serial link (a pseudo-terminal pair, as a board in HITL):
``sim-vehicle hil`` and ``sim-vehicle autopilot`` with the same passphrase, pymavlink as the ground station on the
bridge's UDP link. Unsigned commands reach neither the bridge's gust nor the autopilot; signed ones are answered
(the autopilot's answers routed back by the bridge, signed); a SETUP_SIGNING from the network side is never
forwarded to the autopilot. Loopback only, free ports, bounded waits, every process stopped."""

from __future__ import annotations

import hashlib
import math
import os
import time
from collections.abc import Callable

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from tests.interop.conftest import free_port  # noqa: E402
from tests.interop.pty_pair import null_modem  # noqa: E402
from tests.interop.test_hil_loop import UP_TIMEOUT_S, Proc, spawn  # noqa: E402, F401 - spawn is a fixture

pytestmark = pytest.mark.timeout(150)
PASSPHRASE = "hil signing test"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()


def ack_for(gcs: mavutil.mavfile, command: int, compid: int, timeout_s: float = 3.0) -> int | None:
    """The result of the next COMMAND_ACK for ``command`` from ``compid`` within ``timeout_s``, or None."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
        if m is not None and m.command == command and m.get_srcComponent() == compid:
            return int(m.result)
    return None


def test_signed_hitl_loop_refuses_unsigned_commands_and_never_forwards_setup_signing(
        spawn: Callable[..., Proc]) -> None:  # noqa: F811 - the fixture
    with null_modem() as (dev_b, dev_a):
        g_bridge, g_ap = free_port(), free_port()
        bridge = spawn("bridge", "hil", "--autopilot", f"serial://{dev_b}:921600", "--out",
                       f"udpout://127.0.0.1:{g_bridge}", "--speed", "4", "--signing-passphrase", PASSPHRASE)
        bridge.wait_log("sim-vehicle hil up")
        ap = spawn("autopilot", "autopilot", "--sim", f"serial://{dev_a}:921600", "--out",
                   f"udpout://127.0.0.1:{g_ap}", "--signing-passphrase", PASSPHRASE)
        gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{g_bridge}", source_system=255, source_component=190)
        try:
            gcs.setup_signing(KEY, sign_outgoing=True)  # frames not signed with KEY are dropped on receipt
            seen: set[int] = set()
            deadline = time.monotonic() + UP_TIMEOUT_S
            while seen != {1, 25} and time.monotonic() < deadline:
                m = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
                if m is not None:
                    seen.add(m.get_srcComponent())
            assert seen == {1, 25}, ap.log() + bridge.log()  # both, signed with the key (pymavlink checked them)

            def command(compid: int, cmd: int, *params: float) -> int | None:
                p = list(params) + [math.nan] * (7 - len(params))
                gcs.mav.command_long_send(1, compid, cmd, 0, *p)
                return ack_for(gcs, cmd, compid)

            gcs.mav.signing.sign_outgoing = False
            assert command(25, 31010, 3.0, 3.0, 90.0, 0.0) is None  # the bridge's gust, unsigned: no answer
            assert command(1, 400, 1.0, 0.0) is None  # the autopilot's arm, unsigned: refused (not forwarded)
            gcs.mav.signing.sign_outgoing = True
            assert command(25, 31010, 3.0, 3.0, 90.0, 0.0) == 0
            assert command(1, 400, 1.0, 0.0) is not None  # routed both ways, the answer signed
            assert command(1, 400, 0.0, 0.0) == 0  # disarm

            other = hashlib.sha256(b"someone else's key").digest()
            gcs.mav.setup_signing_send(1, 1, list(other), 0)  # from the network side: kept from the autopilot
            time.sleep(0.5)
            assert command(1, 400, 1.0, 0.0) is not None  # still our key at the autopilot
        finally:
            gcs.close()
        assert "not forwarded to the flight controller" in bridge.log(), bridge.log()
        assert "Signing on" not in ap.log()
