"""gcs.client with a signing key, in-process: an in-memory transport, a scripted autopilot that signs, and a real
``gcs.recorder.Recorder`` read back with the ``mcap`` library.

What it shows: what we send is signed with our key and our own link id; a frame the policy refuses (unsigned,
another key, replayed) never reaches the state and is counted by reason in ``v.signing`` / ``v.link.signing``; it
is still in ``/mavlink/raw`` with its verdict, as every accepted frame is with ``ok``; the key is nowhere in the
file. Without a key nothing is checked, nothing is claimed verified, and signed frames are still seen as signed.
"""

from __future__ import annotations

import asyncio
import hashlib
import json
import time
from pathlib import Path

from jsonschema import Draft202012Validator
from mcap.reader import make_reader

from gcs.client import Vehicle
from gcs.client.signing import SigningMonitor, new_link_id
from gcs.recorder import Recorder
from gcs.recorder.schemas import RAW_FRAME_SCHEMA
from link.codec import Codec
from link.dialect import MAVLinkMessage, mav
from link.heartbeat import heartbeat_message
from link.signing import frame_info, verify
from link.signing_session import SigningSession, key_id
from tests.gcs.test_client_services import MemoryTransport

KEY = hashlib.sha256(b"ground station test").digest()
OTHER = hashlib.sha256(b"another key").digest()
OUR_LINK_ID = 7


def _hb() -> MAVLinkMessage:
    return heartbeat_message(mav_type=mav.MAV_TYPE_QUADROTOR, autopilot=mav.MAV_AUTOPILOT_PX4,
                             base_mode=mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode=0,
                             system_status=mav.MAV_STATE_STANDBY)


def _text(text: str) -> MAVLinkMessage:
    return mav.MAVLink_statustext_message(mav.MAV_SEVERITY_INFO, text.encode())


class SignedAutopilot:
    """System 1 / component 1, signing with ``key`` (None: unsigned) on link id 3."""

    def __init__(self, transport: MemoryTransport, key: bytes | None) -> None:
        self.transport = transport
        session = None if key is None else SigningSession(key, clock=time.time, link_id=3)
        self.codec = Codec(sysid=1, compid=1, signing=session)

    def frame(self, msg: MAVLinkMessage) -> bytes:
        return self.codec.encode(msg)

    def deliver(self, raw: bytes) -> None:
        self.transport._deliver(raw, ("127.0.0.1", 14540))

    def say(self, msg: MAVLinkMessage) -> bytes:
        raw = self.frame(msg)
        self.deliver(raw)
        return raw


async def _connected(key: bytes | None, vehicle_key: bytes | None, rec: Recorder) -> tuple[Vehicle, SignedAutopilot]:
    transport = MemoryTransport()
    v = Vehicle(transport, rec, SigningMonitor(key, OUR_LINK_ID))
    v._tasks = [asyncio.create_task(v._receive_loop())]
    ap = SignedAutopilot(transport, vehicle_key)
    ap.say(_hb())
    for _ in range(1000):
        await asyncio.sleep(0.001)
        if v.sysid == 1:
            break
    assert v.sysid == 1
    return v, ap


async def _settle() -> None:
    for _ in range(20):
        await asyncio.sleep(0.001)


def _raw_records(path: Path) -> list[dict[str, object]]:
    with open(path, "rb") as f:
        return [json.loads(m.data) for _s, ch, m in make_reader(f).iter_messages(log_time_order=False)
                if ch.topic == "/mavlink/raw"]


def _all_data(path: Path) -> bytes:
    with open(path, "rb") as f:
        return b"".join(m.data for _s, _c, m in make_reader(f).iter_messages())


def test_signed_link_drops_refused_frames_counts_them_and_records_them_raw(tmp_path: Path) -> None:
    path = tmp_path / "signed.mcap"

    async def go() -> None:
        with Recorder(path) as rec:
            v, ap = await _connected(KEY, KEY, rec)
            try:
                good = ap.say(_text("signed and good"))
                await _settle()
                ap.deliver(good)  # a replay of a captured frame
                ap.deliver(Codec(sysid=1, compid=1).encode(_text("unsigned spoof")))
                wrong = Codec(sysid=1, compid=1, signing=SigningSession(OTHER, clock=time.time))
                ap.deliver(wrong.encode(_text("wrong key")))
                await _settle()
                v._send_heartbeat(0.0)  # one frame of ours
                await _settle()
                texts = [s.text for s in v.state.statustext]
                assert texts == ["signed and good"]  # the refused ones never reached the state
                sg = v.signing
                assert sg == v.link.signing
                assert sg.active and sg.key_id == key_id(KEY) and sg.link_id == OUR_LINK_ID
                assert sg.verified == 2  # the HEARTBEAT and the good text
                assert sg.rejected == {"unsigned": 1, "bad_signature": 1, "replay": 1, "stale_stream": 0,
                                       "future": 0}
                assert sg.rejected_total == 3 and sg.last_rejected is not None
                assert sg.signed_in == 4 and sg.unsigned_in == 1 and 3 in sg.peer_link_ids
                sent = v._transport.sent  # type: ignore[attr-defined]
                assert sent and all(verify(raw, KEY) for raw in sent)
                assert {frame_info(raw).link_id for raw in sent} == {OUR_LINK_ID}
            finally:
                await v.close()

    asyncio.run(go())
    records = _raw_records(path)
    validator = Draft202012Validator(RAW_FRAME_SCHEMA)
    for r in records:
        validator.validate(r)
    rx = [r for r in records if r["dir"] == "rx"]
    assert [r["verdict"] for r in rx] == ["ok", "ok", "replay", "unsigned", "bad_signature"]
    assert [r["signed"] for r in rx] == [True, True, True, False, True]
    assert rx[0]["link_id"] == 3 and isinstance(rx[0]["sig_timestamp"], int) and len(str(rx[0]["signature"])) == 12
    assert "link_id" not in rx[3]
    tx = [r for r in records if r["dir"] == "tx"]
    assert tx and all(r["signed"] and r["link_id"] == OUR_LINK_ID and "verdict" not in r for r in tx)
    with open(path, "rb") as f:  # the refused frames are on /mavlink/raw only
        texts = [json.loads(m.data)["text"] for _s, ch, m in make_reader(f).iter_messages()
                 if ch.topic == "/mavlink/STATUSTEXT"]
    assert texts == ["signed and good"]
    data = _all_data(path)
    assert KEY not in data and KEY.hex().encode() not in data and KEY.hex().upper().encode() not in data


def test_without_a_key_nothing_is_verified_but_signatures_are_seen(tmp_path: Path) -> None:
    path = tmp_path / "unsigned.mcap"

    async def go() -> None:
        with Recorder(path) as rec:
            v, ap = await _connected(None, KEY, rec)
            try:
                ap.say(_text("from a signing vehicle"))
                ap.say(mav.MAVLink_named_value_int_message(0, b"SIGN_UNSIG", 5))
                ap.say(mav.MAVLink_named_value_int_message(0, b"SIGN_OK", 0))
                ap.say(mav.MAVLink_named_value_int_message(0, b"OTHER", 9))
                await _settle()
                v._send_heartbeat(0.0)
                sg = v.signing
                assert not sg.active and sg.key_id is None and sg.link_id is None
                assert sg.verified == 0 and sg.rejected == {} and sg.signed_in == 5 and sg.unsigned_in == 0
                assert sg.vehicle == {"unsigned": 5, "ok": 0}  # the vehicle's own counters, by reason
                assert not any(frame_info(raw).signed for raw in v._transport.sent)  # type: ignore[attr-defined]
            finally:
                await v.close()

    asyncio.run(go())
    records = _raw_records(path)
    assert records and all("verdict" not in r for r in records)  # recorded without a key: not verified
    assert all(r["signed"] for r in records if r["dir"] == "rx")
    assert not any(r["signed"] for r in records if r["dir"] == "tx")


def test_each_connection_draws_its_own_link_id() -> None:
    ids = {new_link_id() for _ in range(64)}
    assert ids <= set(range(256)) and len(ids) > 1  # the chance of one value 64 times is 256**-63
    assert SigningMonitor(KEY, 200).session.link_id == 200  # type: ignore[union-attr]
    drawn = SigningMonitor(KEY).session
    assert drawn is not None and 0 <= drawn.link_id <= 255
