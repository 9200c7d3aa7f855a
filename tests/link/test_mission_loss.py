"""Mission microservice on a lossy link, with fake clocks: re-requests until a long silence, answer
repeats, timeouts that follow the round trip and progress, cancellation on the wire and its undo.

Endpoint "a" is the GCS (MissionClient 255/190), "b" the vehicle (MissionServer 1/1).
"""

from __future__ import annotations

import pytest

from link.codec import Codec
from link.dialect import mav
from link.mission import (
    MissionClient,
    MissionDownloadDone,
    MissionServer,
    MissionTimeout,
    MissionTimeouts,
    MissionUploadDone,
    MissionUploaded,
    MissionUploadFailed,
    RttEstimator,
)
from tests.link.helpers import ConnectionPair, Endpoint
from tests.link.test_mission import Wire, assert_items_equal, d, make_pair, mavsdk_mission, sent_by, upload, wp

ACCEPTED, CANCELLED = mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_OPERATION_CANCELLED


def mission(n: int) -> list:
    return [wp(i, 473_977_000 + i, 85_455_000 + i, 5.0 + i % 7) for i in range(n)]


def poll_until(pair: ConnectionPair, t0_s: float, t1_s: float, step_s: float = 0.05) -> None:
    k = 1
    while t0_s + k * step_s <= t1_s + 1e-9:
        pair.poll(round(t0_s + k * step_s, 6))
        k += 1


# --- the vehicle re-requests promptly, until a long silence --------------------------------------------
def test_server_re_requests_a_missing_item_until_it_arrives_however_many_tries() -> None:
    """Before: the vehicle cancelled after 5 re-requests of one item. PX4 re-requests until 5 s of silence."""
    pair, client, server = make_pair()
    dropped: list[int] = []

    def drop_item_2_eight_times(to_side: str, msg) -> bool:
        if to_side == "b" and msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 2 and len(dropped) < 8:
            dropped.append(2)
            return True
        return False

    pair.drop = drop_item_2_eight_times
    upload(pair, client, mavsdk_mission(), 0.0)
    poll_until(pair, 0.0, 2.5)
    assert len(dropped) == 8
    assert pair.sides["a"].events == [MissionUploadDone(0, ACCEPTED)]
    assert_items_equal(server.items(), mavsdk_mission())
    assert [m["seq"] for m in sent_by(pair.sides["a"], "MISSION_REQUEST_INT")].count(2) == 9


def test_server_cancels_after_five_seconds_of_silence_and_keeps_the_old_mission() -> None:
    pair, client, server = make_pair(MissionTimeouts(silence_s=30.0))  # only the vehicle gives up here
    old = mission(2)
    upload(pair, client, old, 0.0)
    pair.drop = lambda to_side, msg: to_side == "b" and msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 2
    upload(pair, client, mavsdk_mission(), 10.0)
    poll_until(pair, 10.0, 14.95)
    assert client.busy and not any(isinstance(e, MissionUploadFailed) for e in pair.sides["b"].events)
    requests_2 = [m["seq"] for m in sent_by(pair.sides["a"], "MISSION_REQUEST_INT")].count(2)
    assert requests_2 == 1 + 19  # the first request, then one every 0.25 s
    pair.poll(15.0)
    assert pair.sides["b"].events[-1] == MissionUploadFailed(0, "item 2 not received within 5 s")
    assert pair.sides["a"].events[-1] == MissionUploadDone(0, CANCELLED) and not client.busy
    assert_items_equal(server.items(), old)


def test_server_re_requests_later_when_the_uploader_answers_slowly() -> None:
    """A starved or slow uploader answers 0.3 s after each request: the vehicle then waits longer than
    250 ms before re-requesting (each needless re-request costs MAVSDK one of its 5 tries), but at most
    0.4 s (MAVSDK counts every 0.5 s without a request as a try too)."""
    wire, server = Wire(), MissionServer(sysid=1, compid=1)
    items = mission(20)
    now = 0.0
    server.handle(wire.to_vehicle(mav.MAVLink_mission_count_message(1, 1, 20, 0)), now)
    for item in items[:12]:
        now += 0.3
        out = server.handle(wire.to_vehicle(item.to_message(1, 1)), now)
        assert [m.seq for m in out.messages] == [item.seq + 1]
    assert server.rtt.rtt_s == pytest.approx(0.3)
    t0 = now
    polls = {round(0.05 * k, 2): server.poll(t0 + 0.05 * k).messages for k in range(1, 30)}
    assert [t for t, msgs in polls.items() if msgs][:1] == [0.4]  # 4 x 0.3 s capped at 0.4 s, not 0.25 s


def test_after_a_stall_the_server_lets_the_caller_read_before_re_requesting() -> None:
    wire, server = Wire(), MissionServer(sysid=1, compid=1)
    server.handle(wire.to_vehicle(mav.MAVLink_mission_count_message(1, 1, 3, 0)), 0.0)
    assert server.poll(0.05).messages == []
    assert server.poll(0.6).messages == []  # not polled for 0.55 s: the item may be unread in the socket
    out = server.handle(wire.to_vehicle(mission(3)[0].to_message(1, 1)), 0.61)  # ... and it was
    assert [m.seq for m in out.messages] == [1]
    polls = {round(0.6 + 0.05 * k, 2): server.poll(0.6 + 0.05 * k).messages for k in range(1, 8)}
    assert not any(polls.values())  # item 1 is not overdue (the 0.61 s first answer also stretched the wait)


def test_server_repeats_answers_until_the_peer_speaks_but_never_count_or_requests() -> None:
    wire, server = Wire(), MissionServer(sysid=1, compid=1)
    server.handle(wire.to_vehicle(mav.MAVLink_mission_count_message(1, 1, 1, 0)), 0.0)
    out = server.handle(wire.to_vehicle(mission(1)[0].to_message(1, 1)), 0.01)
    assert [m.get_type() for m in out.messages] == ["MISSION_ACK"]
    repeats = [[m.to_dict()["type"] for m in server.poll(t).messages] for t in (0.05, 0.11, 0.15, 0.22, 0.5)]
    assert repeats == [[], [ACCEPTED], [], [ACCEPTED], []]  # two repeats, 0.1 s apart, then done
    assert server.handle(wire.to_vehicle(mav.MAVLink_mission_request_list_message(1, 1, 0)), 1.0).messages[
        0].get_type() == "MISSION_COUNT"
    assert server.poll(1.2).messages == []  # COUNT is not repeated
    server.handle(wire.to_vehicle(mav.MAVLink_mission_request_int_message(1, 1, 0, 0)), 2.0)
    assert [m.get_type() for m in server.poll(2.1).messages] == ["MISSION_ITEM_INT"]
    server.handle(wire.to_vehicle(mav.MAVLink_mission_ack_message(1, 1, ACCEPTED, 0)), 2.15)
    assert server.poll(2.3).messages == []  # the peer spoke: no more repeats


def test_one_lost_item_answer_does_not_cost_the_downloader_a_retry() -> None:
    pair, client, server = make_pair()
    upload(pair, client, mission(3), 0.0)
    lost: list[int] = []

    def drop_first_item_1(to_side: str, msg) -> bool:
        if to_side == "a" and msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 1 and not lost:
            lost.append(1)
            return True
        return False

    pair.drop = drop_first_item_1
    pair.send("a", client.download(1.0))
    pair.pump(1.0)
    pair.poll(1.1)  # the vehicle's repeat, before the client's 0.25 s re-request
    assert lost == [1] and isinstance(pair.sides["a"].events[-1], MissionDownloadDone)
    assert [m["seq"] for m in sent_by(pair.sides["b"], "MISSION_REQUEST_INT")] == [0, 1, 2]


# --- the client: no retry count, progress, round trip ------------------------------------------------
@pytest.mark.parametrize(("operation", "name"), [("upload", "MISSION_COUNT"), ("download", "MISSION_REQUEST_LIST"),
                                                 ("clear", "MISSION_CLEAR_ALL")])
def test_client_gives_a_silent_vehicle_first_answer_s_then_cancels_on_the_wire(operation: str, name: str) -> None:
    client = MissionClient(sysid=255, compid=190, target_system=1, target_component=1)
    pair = ConnectionPair(Endpoint(Codec(sysid=255, compid=190), [client]), Endpoint(Codec(sysid=1, compid=1), []))
    start = {"upload": lambda: client.upload(mission(3), 0.0), "download": lambda: client.download(0.0),
             "clear": lambda: client.clear(0.0)}[operation]
    pair.send("a", start())
    poll_until(pair, 0.0, 2.45)
    assert pair.sides["a"].events == [] and client.busy
    pair.poll(2.5)
    suffix = "" if operation == "clear" else "; cancelled on the vehicle"
    assert pair.sides["a"].events == [MissionTimeout(0, operation, "no answer within 2.5 s" + suffix)]
    vehicle = pair.sides["b"]
    assert len(sent_by(vehicle, name)) == 10  # 0, 0.25, ..., 2.25 s
    cancel = d("MISSION_ACK", target_system=1, target_component=1, type=CANCELLED, mission_type=0)
    assert sent_by(vehicle, "MISSION_ACK") == ([] if operation == "clear" else [cancel] * 3)


def test_a_download_that_still_advances_is_never_timed_out() -> None:
    """4 of every 5 item requests are lost: 40 items take ~40 s, far beyond any fixed bound, and complete."""
    pair, client, server = make_pair()
    items = mission(40)
    upload(pair, client, items, 0.0)
    n = [0]

    def drop_four_of_five_requests(to_side: str, msg) -> bool:
        if to_side == "b" and msg.get_type() == "MISSION_REQUEST_INT":
            n[0] += 1
            return n[0] % 5 != 0
        return False

    pair.drop = drop_four_of_five_requests
    pair.send("a", client.download(1.0))
    pair.pump(1.0)
    poll_until(pair, 1.0, 60.0)
    done = [e for e in pair.sides["a"].events if isinstance(e, MissionDownloadDone)]
    assert len(done) == 1 and done[0].result == ACCEPTED
    assert_items_equal(done[0].items, items)
    assert not any(isinstance(e, MissionTimeout) for e in pair.sides["a"].events)


def test_client_fails_after_silence_s_without_progress_and_says_where() -> None:
    pair, client, server = make_pair(MissionTimeouts(silence_s=3.0))
    upload(pair, client, mission(10), 0.0)
    pair.drop = lambda to_side, msg: to_side == "a" and msg.get_type() == "MISSION_ITEM_INT" and msg.seq >= 4
    pair.send("a", client.download(1.0))
    pair.pump(1.0)
    poll_until(pair, 1.0, 3.95)
    assert client.busy
    pair.poll(4.0)
    assert pair.sides["a"].events[-1] == MissionTimeout(
        0, "download", "no progress for 3 s after 4 of 10 items; cancelled on the vehicle")


def test_rtt_estimator_and_the_client_wait_follow_a_slow_link() -> None:
    t = MissionTimeouts()
    rtt = RttEstimator()
    assert rtt.wait_s(t) == 0.25
    for _ in range(20):
        rtt.sample(0.002)
    assert rtt.wait_s(t) == 0.25  # a fast link keeps the protocol's 250 ms
    for _ in range(50):
        rtt.sample(0.4)
    assert rtt.wait_s(t) == 1.6  # 4 round trips
    for _ in range(7):
        rtt.sample(0.5)  # a minority of late answers (the vehicle's repeats) does not move the median
    assert rtt.rtt_s == 0.4
    for _ in range(20):
        rtt.sample(1.0)
    assert rtt.wait_s(t) == 2.0  # capped at max_item_s

    wire = Wire()
    client = MissionClient(sysid=255, compid=190, target_system=1, target_component=1)
    now = 0.0
    client.download(now)
    now += 0.4
    client.handle(wire.to_gcs(mav.MAVLink_mission_count_message(255, 190, 30, 0)), now)
    for seq in range(29):  # the vehicle answers every request 0.4 s later
        now += 0.4
        out = client.handle(wire.to_gcs(mission(30)[seq].to_message(255, 190)), now)
        assert [m.seq for m in out.messages] == [seq + 1]
    assert client.rtt.samples == 30 and abs(client.rtt.rtt_s - 0.4) < 0.01
    assert client.poll(now + 0.5).messages == []  # a 250 ms timer would have re-sent three times by now
    assert [m.seq for m in client.poll(now + 2.0).messages] == [29]


def test_rejects_bad_timeouts() -> None:
    for kw in ({"item_s": 0.0}, {"silence_s": float("nan")}, {"first_answer_s": -1.0}, {"cancel_copies": 0},
               {"item_s": 3.0, "max_item_s": 2.0}):
        with pytest.raises(ValueError):
            MissionTimeouts(**kw)  # type: ignore[arg-type]


# --- cancellation: on the wire, and undone if the vehicle had already stored --------------------------
def test_cancel_mid_upload_ends_the_vehicle_transaction_and_frees_the_client() -> None:
    pair, client, server = make_pair()
    old = mission(2)
    upload(pair, client, old, 0.0)
    pair.drop = lambda to_side, msg: to_side == "b" and msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 5
    upload(pair, client, mission(50), 1.0)
    pair.send("a", client.cancel(1.1))
    pair.pump(1.1)
    assert not client.busy
    assert pair.sides["b"].events[-1] == MissionUploadFailed(0, f"uploader sent MISSION_ACK {CANCELLED}")
    n_requests = len(sent_by(pair.sides["a"], "MISSION_REQUEST_INT"))
    poll_until(pair, 1.1, 3.0)
    assert len(sent_by(pair.sides["a"], "MISSION_REQUEST_INT")) == n_requests  # the vehicle stopped asking
    assert_items_equal(server.items(), old)
    pair.drop = lambda to_side, msg: False
    upload(pair, client, mission(4), 3.0)  # a retry starts at once
    assert pair.sides["a"].events[-1] == MissionUploadDone(0, ACCEPTED)


def test_an_upload_the_client_gave_up_on_after_the_vehicle_stored_it_is_undone() -> None:
    """Every ACK to the GCS is lost: the vehicle stores the new mission, the client reports failure and
    cancels; the vehicle must not keep the mission the client reported as failed."""
    pair, client, server = make_pair(MissionTimeouts(silence_s=2.0))
    old, new = mission(3), mission(6)
    upload(pair, client, old, 0.0)
    pair.drop = lambda to_side, msg: to_side == "a" and msg.get_type() == "MISSION_ACK"
    upload(pair, client, new, 1.0)
    assert_items_equal(server.items(), new)
    poll_until(pair, 1.0, 3.0)
    assert pair.sides["a"].events[-1] == MissionTimeout(
        0, "upload", "no MISSION_ACK within 2 s of the last item; cancelled on the vehicle")
    assert pair.sides["b"].events[-1] == MissionUploaded(0, server.items(), restored=True)
    assert_items_equal(server.items(), old)
    assert len(sent_by(pair.sides["b"], "MISSION_ITEM_INT")) > 3 + 6  # the last item was re-sent meanwhile


def test_a_cancelled_download_after_a_good_upload_undoes_nothing() -> None:
    pair, client, server = make_pair()
    new = mission(4)
    upload(pair, client, new, 0.0)
    assert pair.sides["a"].events[-1] == MissionUploadDone(0, ACCEPTED)
    pair.drop = lambda to_side, msg: to_side == "a"  # nothing comes back
    pair.send("a", client.download(1.0))
    pair.pump(1.0)
    pair.send("a", client.cancel(1.5))
    pair.pump(1.5)
    assert_items_equal(server.items(), new)
    assert not any(getattr(e, "restored", False) for e in pair.sides["b"].events)


def test_a_late_repeated_ack_does_not_end_the_next_upload() -> None:
    wire = Wire()
    client = MissionClient(sysid=255, compid=190, target_system=1, target_component=1)
    client.upload(mission(3), 0.0)
    out = client.handle(wire.to_gcs(mav.MAVLink_mission_ack_message(255, 190, ACCEPTED, 0)), 0.01)
    assert out.events == [] and client.busy  # an ACCEPTED before our last item is a stale repeat
    out = client.handle(wire.to_gcs(mav.MAVLink_mission_ack_message(255, 190, mav.MAV_MISSION_NO_SPACE, 0)), 0.02)
    assert out.events == [MissionUploadDone(0, mav.MAV_MISSION_NO_SPACE)]


def test_a_repeated_upload_ack_is_not_taken_for_a_download_or_clear_answer() -> None:
    """Found by the lossy bench: the upload ACK's repeat reached a download started at once, which ended
    with no items; a clear could likewise be reported done while its CLEAR_ALL was lost."""
    wire = Wire()
    client = MissionClient(sysid=255, compid=190, target_system=1, target_component=1)
    ack = wire.to_gcs(mav.MAVLink_mission_ack_message(255, 190, ACCEPTED, 0))
    client.upload(mission(1), 0.0)
    client.handle(wire.to_gcs(mav.MAVLink_mission_request_int_message(255, 190, 0, 0)), 0.01)
    assert client.handle(ack, 0.02).events == [MissionUploadDone(0, ACCEPTED)]
    client.download(0.03)
    assert client.handle(ack, 0.12).events == [] and client.busy
    client.cancel(0.2)
    client.clear(0.21)
    assert client.handle(ack, 0.22).events == [] and client.busy
    out = client.poll(0.46)
    assert [m.get_type() for m in out.messages] == ["MISSION_CLEAR_ALL"]
    assert client.handle(ack, 0.6).events != [] and not client.busy
