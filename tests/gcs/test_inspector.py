"""The MAVLink inspector's model (gcs.client.inspector), in memory with a fake clock: entries only from accepted
frames, rates over the window, fields and units from the XML, bounded sources and memory under a flood, series."""

from __future__ import annotations

import asyncio
import math
import random
import tracemalloc

import numpy as np
import pytest

from gcs.client.inspector import (
    MAX_SERIES,
    MAX_SOURCES,
    RATE_WINDOW_S,
    SERIES_POINTS,
    FieldKey,
    MessageInspector,
    MessageKey,
    field_value,
    fields_of,
)
from gcs.client.vehicle import Vehicle
from link.codec import Codec
from link.dialect import mav


def _att(t_ms: int = 0, roll: float = 0.1) -> object:
    return mav.MAVLink_attitude_message(t_ms, roll, -0.2, 0.3, 0.01, 0.02, 0.03)


def _hb() -> object:
    return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0x81, 4 << 16 | 3 << 24,
                                         mav.MAV_STATE_ACTIVE, 3)


def test_rates_over_the_window_and_decay_after_the_stream_stops() -> None:
    insp = MessageInspector()
    t = 0.0
    for k in range(1000):  # 20 s of ATTITUDE at 50 Hz, HEARTBEAT at 1 Hz, HOME_POSITION at 0.5 Hz
        t = k * 0.02
        insp.feed(1, 1, _att(k * 20), t)
        if k % 50 == 0:
            insp.feed(1, 1, _hb(), t)
        if k % 100 == 0:
            insp.feed(1, 1, mav.MAVLink_home_position_message(0, 0, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0), t)
    rows = {r.key.name: r for r in insp.snapshot(t + 0.01).rows}
    assert rows["ATTITUDE"].count == 1000
    assert rows["ATTITUDE"].rate_hz == pytest.approx(50.0, rel=0.01)
    assert rows["HEARTBEAT"].rate_hz == pytest.approx(1.0, rel=0.05)
    assert rows["HOME_POSITION"].rate_hz == pytest.approx(0.5, rel=0.05)
    assert rows["ATTITUDE"].age_s == pytest.approx(0.01)
    later = {r.key.name: r for r in insp.snapshot(t + 1.0).rows}  # stopped 1 s ago: 4 s of 50 Hz in the window
    assert later["ATTITUDE"].rate_hz == pytest.approx(40.0, rel=0.02)
    assert later["HEARTBEAT"].rate_hz == pytest.approx(1.0, rel=0.05)  # not late yet
    late = {r.key.name: r for r in insp.snapshot(t + 4.5).rows}
    assert late["ATTITUDE"].rate_hz == pytest.approx(1 / 4.5)  # a few left in the window: 1 / time since the last
    assert late["HEARTBEAT"].rate_hz == 0.0  # its last one is 5.5 s old
    gone = {r.key.name: r for r in insp.snapshot(t + RATE_WINDOW_S + 0.1).rows}
    assert gone["ATTITUDE"].rate_hz == 0.0 and gone["ATTITUDE"].count == 1000


def test_bursts_after_a_stall_do_not_inflate_a_fast_rate() -> None:
    insp = MessageInspector()
    for k in range(100):  # 200 Hz arriving as 40 frames at once every 0.2 s (a link thread reading a backlog)
        for _ in range(40):
            insp.feed(1, 1, _att(), k * 0.2)
    rate = insp.snapshot(99 * 0.2 + 0.1).rows[0].rate_hz
    assert rate == pytest.approx(200.0, rel=0.03)


def test_only_frames_the_codec_accepted_create_entries() -> None:
    rng = random.Random(7)
    vehicle, gcs = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    insp = MessageInspector()
    good = vehicle.encode(_att())
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    forged_len = bytearray(vehicle.encode(_hb()))
    forged_len[1] = 3  # wrong payload length: its CRC no longer fits
    for data in (bytes(rng.getrandbits(8) for _ in range(300)), bytes(bad_crc), bytes(forged_len), good):
        for frame in gcs.decode_datagram(data):
            insp.on_frame(frame, 1.0)
    assert gcs.stats.bad >= 2
    assert [str(k) for k in insp.message_keys()] == ["1:1 ATTITUDE"]


def test_fields_arrays_units_and_enum_names() -> None:
    q = mav.MAVLink_attitude_quaternion_message(1, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3, [0.5, 0.6, 0.7, 0.8])
    f = {v.name: v for v in fields_of(q)}
    assert f["repr_offset_q[2]"].value == pytest.approx(0.7) and f["rollspeed"].unit == "rad/s"
    assert f["time_boot_ms"].unit == "ms"
    servo = mav.MAVLink_servo_output_raw_message(10, 0, *([1500] * 8))
    assert {v.name: v.unit for v in fields_of(servo)}["servo1_raw"] == "us"
    ctl = mav.MAVLink_debug_float_array_message(5, b"CTL", 1, [float(i) for i in range(58)])
    names = [v.name for v in fields_of(ctl)]
    assert "data[57]" in names and "name" not in names and field_value(ctl, "data[3]") == 3.0
    assert field_value(ctl, "data[58]") is None and field_value(ctl, "name") is None
    assert field_value(ctl, "nope") is None and field_value(ctl, "data[x]") is None
    text = mav.MAVLink_statustext_message(4, b"hello")
    assert [v.name for v in fields_of(text)] == ["severity", "id", "chunk_seq"]
    hb = {v.name: v for v in fields_of(_hb())}
    assert hb["system_status"].enum == "ACTIVE" and hb["type"].enum == "QUADROTOR"
    assert hb["custom_mode"].value == float(4 << 16 | 3 << 24)


def test_a_flood_of_forged_sysids_stays_within_64_sources_and_never_evicts_the_vehicle() -> None:
    insp = MessageInspector()
    insp.vehicle_sysid = 1
    insp.feed(1, 1, _hb(), 0.0)
    for i in range(3000):
        insp.feed(2 + i % 250, i // 250, _att(), i * 1e-3)
    snap = insp.snapshot(6.0)
    assert snap.sources == MAX_SOURCES and len(insp.sources) == MAX_SOURCES
    assert (1, 1) in insp.sources
    assert snap.refused_sources == 3000 - (MAX_SOURCES - 1)  # every forged pair beyond the room, once each
    assert snap.refused_frames == 3000 - (MAX_SOURCES - 1)
    insp.feed(1, 25, _att(), 7.0)  # a new component of the vehicle (the HIL bridge) takes a forged one's place
    assert (1, 25) in insp.sources and (1, 1) in insp.sources and len(insp.sources) == MAX_SOURCES
    assert insp.evicted_sources == 1
    assert (2, 0) not in insp.sources  # the least recently heard forged source went


def test_before_the_vehicle_is_known_the_first_64_win() -> None:
    insp = MessageInspector(max_sources=3)
    for s in range(2, 10):
        insp.feed(s, 1, _att(), 0.0)
    assert insp.sources == [(2, 1), (3, 1), (4, 1)] and insp.refused_sources == 5


def test_memory_stays_bounded_under_a_flood_of_valid_frames_from_new_sources() -> None:
    insp = MessageInspector()
    msgs = [_att(), _hb(), mav.MAVLink_sys_status_message(0, 0, 0, 500, 12000, -1, 80, 0, 0, 0, 0, 0, 0),
            mav.MAVLink_servo_output_raw_message(10, 0, *([1500] * 8))]
    for i in range(MAX_SOURCES):  # saturate: 64 sources with 4 message types each
        for m in msgs:
            insp.feed(100 + i, 1, m, 0.0)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for i in range(20_000):  # every one from a source never seen: all refused
            insp.feed(i % 250 + 1, 2 + i // 250, msgs[i % 4], 1.0 + i * 1e-4)
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert len(insp.sources) == MAX_SOURCES
    assert grown < 600_000, grown  # the bounded set of refused ids (4096 at most), nothing per frame


def test_series_of_picked_fields_cover_the_span_and_stay_bounded() -> None:
    insp = MessageInspector()
    roll = FieldKey(MessageKey(1, 1, "ATTITUDE"), "roll")
    q2 = FieldKey(MessageKey(1, 1, "ATTITUDE_QUATERNION"), "repr_offset_q[2]")
    insp.feed(1, 1, _att(), 0.0)
    assert insp.watch(roll) and insp.watch(q2) and insp.watch(roll)
    for k in range(1, 6001):  # 120 s at 50 Hz: more than the ring holds
        t = k * 0.02
        insp.feed(1, 1, _att(k * 20, roll=math.sin(t)), t)
        if k % 5 == 0:
            insp.feed(1, 1, mav.MAVLink_attitude_quaternion_message(k, 1, 0, 0, 0, 0, 0, 0, [0, 0, t, 0]), t)
    snap = insp.snapshot(120.0, span_s=30.0)
    by = {s.key: s for s in snap.series}
    r = by[roll]
    assert r.unit == "rad" and r.t_s.size == 1501 and r.t_s[0] == pytest.approx(-30.0) and r.t_s[-1] == 0.0
    np.testing.assert_allclose(r.values, np.sin(120.0 + r.t_s), atol=1e-6)  # float32 on the wire
    assert by[q2].values[-1] == pytest.approx(120.0, rel=1e-6) and by[q2].t_s.size == 301
    whole = {s.key: s for s in insp.snapshot(120.0, span_s=1e9).series}[roll]
    assert whole.t_s.size == SERIES_POINTS  # the ring: the oldest are gone
    assert np.all(np.diff(whole.t_s) > 0)
    insp.unwatch(roll)
    assert insp.watched == [q2]
    for i in range(MAX_SERIES - 1):
        assert insp.watch(FieldKey(MessageKey(1, 1, "ATTITUDE"), f"f{i}"))
    assert not insp.watch(roll)


class _FakeTransport:
    """Datagrams in from a list, sends counted: the Vehicle's receive path without a socket."""

    datagram = True

    def __init__(self, datagrams: list[bytes]) -> None:
        self._q: asyncio.Queue[bytes] = asyncio.Queue()
        for d in datagrams:
            self._q.put_nowait(d)
        self.sent = 0

    async def recv(self) -> tuple[bytes, object]:
        return await self._q.get(), ("127.0.0.1", 1)

    def send(self, data: bytes) -> None:
        self.sent += 1

    async def close(self) -> None:
        pass


def test_the_vehicle_feeds_its_inspector_from_the_receive_path() -> None:
    vehicle, forger = Codec(sysid=1, compid=1), Codec(sysid=77, compid=1)
    grams = [b"\xfd\x09garbage" * 5, vehicle.encode(_hb()), vehicle.encode(_att()), forger.encode(_att())]

    async def main() -> list[str]:
        v = Vehicle(_FakeTransport(grams))  # type: ignore[arg-type]
        task = asyncio.create_task(v._receive_loop())
        for _ in range(50):
            await asyncio.sleep(0)
        task.cancel()
        assert v.inspector.vehicle_sysid == 1
        return [str(k) for k in v.inspector.message_keys()]

    assert asyncio.run(main()) == ["1:1 ATTITUDE", "1:1 HEARTBEAT", "77:1 ATTITUDE"]


def test_the_threaded_inspector_publishes_snapshots_from_the_link_thread() -> None:
    import time

    from gcs.client.inspector_thread import ThreadedInspector
    from gcs.client.threaded import LinkThread

    thread = LinkThread(name="test-inspector")
    insp = MessageInspector(clock=thread.loop.time)
    ti = ThreadedInspector(thread.loop, insp)
    publisher = thread.submit(ti.publish())
    roll = FieldKey(MessageKey(1, 1, "ATTITUDE"), "roll")

    def feed(n: int) -> None:  # on the link loop, as the receive path does
        for _ in range(n):
            insp.feed(1, 1, _att(roll=0.25), thread.loop.time())

    def wait(cond: object, what: str) -> object:
        deadline = time.monotonic() + 10.0
        while True:
            snap = ti.snapshot(detail=roll.message)
            if cond(snap):  # type: ignore[operator]
                return snap
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            time.sleep(0.01)

    try:
        assert ti.snapshot().rows == []  # nothing published yet: an empty snapshot, at once
        thread.loop.call_soon_threadsafe(feed, 10)
        snap = wait(lambda s: s.rows and s.rows[0].count == 10 and s.detail == roll.message, "the first rows")
        assert [f.name for f in snap.fields][:2] == ["time_boot_ms", "roll"]  # type: ignore[attr-defined]
        assert ti.watch(roll)
        wait(lambda s: len(s.series) == 1, "the picked field")
        thread.loop.call_soon_threadsafe(feed, 5)
        snap = wait(lambda s: s.series and s.series[0].values.size == 5, "its samples")
        assert snap.series[0].values.tolist() == [0.25] * 5  # type: ignore[attr-defined]
        ti.unwatch(roll)
        wait(lambda s: not s.series, "unpicked")
    finally:
        publisher.cancel()
        thread.stop()


def _nvf(t_ms: int, name: bytes, value: float) -> object:
    return mav.MAVLink_named_value_float_message(t_ms, name, value)


def test_named_values_get_a_row_and_a_series_per_name() -> None:
    """Our U1..U4 (NAMED_VALUE_FLOAT at 5 Hz each) are four rows at 5 Hz, not one at 20 Hz, and a plot of U2's
    value holds U2 alone (they used to share a row, and a plot of ``value`` interleaved the four)."""
    insp = MessageInspector()
    u2 = FieldKey(MessageKey(1, 1, "NAMED_VALUE_FLOAT[U2]"), "value")
    assert insp.watch(u2)
    for k in range(50):  # 10 s
        t = k * 0.2
        for i, name in enumerate((b"U1", b"U2", b"U3", b"U4")):
            insp.feed(1, 1, _nvf(k * 200, name, 10.0 * i + k), t)
    snap = insp.snapshot(10.0, span_s=60.0)
    rows = {r.key.name: r for r in snap.rows}
    assert sorted(rows) == [f"NAMED_VALUE_FLOAT[U{i}]" for i in (1, 2, 3, 4)]
    assert all(r.count == 50 and r.rate_hz == pytest.approx(5.0, rel=0.1) for r in rows.values())
    series = {s.key: s for s in snap.series}[u2]
    np.testing.assert_allclose(series.values, 10.0 + np.arange(50))


def test_named_rows_are_bounded_and_their_names_sanitised() -> None:
    """A sender inventing names gets at most 32 rows per named type (further names share the plain row), and a
    name's markup, brackets and control characters never reach a label."""
    insp = MessageInspector()
    for i in range(200):
        insp.feed(1, 1, _nvf(i, f"n{i}".encode(), 1.0), i * 0.01)
    insp.feed(1, 1, _nvf(0, b"[red]x\x1b", 2.0), 3.0)
    names = [r.key.name for r in insp.snapshot(3.0).rows]
    assert sum(n.startswith("NAMED_VALUE_FLOAT[") for n in names) == 32 and "NAMED_VALUE_FLOAT" in names
    plain = {r.key.name: r for r in insp.snapshot(3.0).rows}["NAMED_VALUE_FLOAT"]
    assert plain.count == 200 - 32 + 1
    fresh = MessageInspector()
    fresh.feed(1, 1, _nvf(0, b"[red]x\x1b", 2.0), 0.0)
    assert [r.key.name for r in fresh.snapshot(0.0).rows] == ["NAMED_VALUE_FLOAT[?red?x?]"]
