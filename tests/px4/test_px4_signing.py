"""Real PX4 v1.18 SITL (SIH, airframe 10040) with MAVLink 2 signing, flown by a signed pymavlink ground station
(``make test-px4``; skipped without a PX4 build, see conftest.py). docs/px4-sitl.md, "Signing", says what was found.

PX4 v1.18 has no MAV_SIGN_CFG (removed upstream before v1.18): signing is on while its key file
``<rootfs>/mavlink/mavlink-signing-key.bin`` exists, and the first SETUP_SIGNING on any link, unsigned, sets it.
Then: every frame it sends is signed; an unsigned or wrong-key command gets no answer at all; a command signed
with the key is executed (arm, take off, land); a SETUP_SIGNING while armed is rejected.
"""

from __future__ import annotations

import hashlib
import math
import os
import stat
import time
from typing import Any

import pytest

from tests.px4.conftest import GCS_PORT, Px4Sih

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink
KEY = hashlib.sha256(b"px4-sih-signing").digest()
OTHER_KEY = hashlib.sha256(b"someone else").digest()
ARMED = mav.MAV_MODE_FLAG_SAFETY_ARMED


def _signed(msg: Any) -> bool:
    return bool(msg.get_header().incompat_flags & mav.MAVLINK_IFLAG_SIGNED)


def _timestamp() -> int:
    return int((time.time() - 1_420_070_400) * 1e5)


class Gcs:
    """pymavlink on udpin://127.0.0.1:14550 (PX4's ground-station link), sysid 255/190."""

    def __init__(self, sysid: int) -> None:
        self.sysid = sysid
        self.m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{GCS_PORT}", source_system=255, source_component=190)
        self.texts: list[str] = []
        self.armed = False

    def recv(self, timeout: float = 0.5) -> Any | None:
        msg = self.m.recv_match(blocking=True, timeout=timeout)
        if msg is None or msg.get_type() == "BAD_DATA" or msg.get_srcSystem() != self.sysid:
            return None
        if msg.get_type() == "STATUSTEXT":
            self.texts.append(msg.text)
        elif msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 1:
            self.armed = bool(msg.base_mode & ARMED)
        return msg

    def wait(self, pred: Any, timeout: float, what: str) -> Any:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.recv()
            if msg is not None and pred(msg):
                return msg
        raise AssertionError(f"no {what} within {timeout} s; PX4 said {self.texts[-5:]}")

    def command(self, command: int, *params: float, mav_obj: Any = None, timeout: float = 2.0) -> Any | None:
        """COMMAND_LONG to PX4 (packed by ``mav_obj``, the connection's own by default); its ACK or None."""
        p = (list(params) + [0.0] * 7)[:7]
        packer = mav_obj or self.m.mav
        self.m.write(packer.command_long_encode(self.sysid, 1, command, 0, *p).pack(packer))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.recv()
            if msg is not None and msg.get_type() == "COMMAND_ACK" and msg.command == command:
                return msg
        return None


def _packer(key: bytes | None) -> Any:
    p = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    if key is not None:
        p.signing.secret_key, p.signing.sign_outgoing = key, True
        p.signing.link_id, p.signing.timestamp = 0, _timestamp()
    return p


@pytest.mark.timeout(240)
def test_px4_sih_signs_after_setup_signing_refuses_unsigned_and_flies_signed(px4_sih: Px4Sih) -> None:
    g = Gcs(px4_sih.sysid)
    try:
        g.wait(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1, 60, "PX4 heartbeat")
        assert not _signed(g.wait(lambda m: True, 5, "a frame")), "PX4 signs before any key"
        ack = g.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, mav_obj=_packer(None))
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, "unsigned request before the key"

        # the key: SETUP_SIGNING, unsigned, over the UDP link (PX4 takes the first one on any link)
        g.m.mav.setup_signing_send(px4_sih.sysid, 1, list(KEY), _timestamp())
        g.m.setup_signing(KEY, sign_outgoing=True)
        frames = [g.wait(lambda m: True, 5, "a frame") for _ in range(30)]
        assert all(_signed(f) for f in frames), [f.get_type() for f in frames if not _signed(f)]
        key_file = px4_sih.wd / "mavlink" / "mavlink-signing-key.bin"
        assert key_file.read_bytes()[:32] == KEY and len(key_file.read_bytes()) == 40
        assert stat.S_IMODE(key_file.stat().st_mode) == 0o600

        # refused: no ACK at all, and it stays disarmed
        for what, key in (("unsigned", None), ("wrong key", OTHER_KEY)):
            ack = g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, mav_obj=_packer(key), timeout=2.0)
            assert ack is None, f"{what} arm answered: {ack}"
        assert not g.armed

        # signed with the key: arm (once PX4's estimator is ready), take off, land, auto-disarm
        deadline = time.monotonic() + 90
        while True:
            ack = g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            if ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED:
                break
            assert time.monotonic() < deadline, f"signed arm never accepted: {ack}; PX4 said {g.texts[-5:]}"
            time.sleep(2.0)
        g.wait(lambda m: g.armed, 5, "armed HEARTBEAT")
        # a SETUP_SIGNING while armed is rejected (PX4 v1.18), the old key stays
        g.m.mav.setup_signing_send(px4_sih.sysid, 1, list(OTHER_KEY), _timestamp())
        ack = g.command(mav.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7))
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
        g.wait(lambda m: m.get_type() == "GLOBAL_POSITION_INT" and m.relative_alt > 2000, 60, "2 m up")
        ack = g.command(mav.MAV_CMD_NAV_LAND, *([math.nan] * 7))
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
        g.wait(lambda m: m.get_type() == "HEARTBEAT" and not g.armed, 90, "disarmed after landing")
    finally:
        g.m.close()
    log = px4_sih.px4_text()
    assert "MAVLink signing key accepted" in log, log[-3000:]
    assert "MAVLink signing: rejected while armed" in log or any("rejected while armed" in t for t in g.texts), \
        (log[-3000:], g.texts)
    assert key_file.read_bytes()[:32] == KEY
