"""Command microservice: a GCS CommandClient against a vehicle CommandServer over a ConnectionPair.

Side "a" is the vehicle (1/1) running a CommandServer and a tiny application that answers every
CommandRequest at once; side "b" is the GCS (255/190) running a CommandClient. Time only moves when
a test passes a new ``now_s``.
"""

from __future__ import annotations

import math

import pytest

from link.codec import Codec, Frame
from link.command import (
    CommandClient,
    CommandProgress,
    CommandRequest,
    CommandResult,
    CommandServer,
    CommandTimeout,
)
from link.dialect import MAVLinkMessage, mav
from link.errors import LocalProtocolError
from link.service import Output
from tests.link.helpers import ConnectionPair, Endpoint

NAN = math.nan
ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM  # 400
TAKEOFF = mav.MAV_CMD_NAV_TAKEOFF  # 22
ACCEPTED = mav.MAV_RESULT_ACCEPTED  # 0
DENIED = mav.MAV_RESULT_DENIED  # 2
IN_PROGRESS = mav.MAV_RESULT_IN_PROGRESS  # 5
ARM_PARAMS = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def accepted(command: int, progress: int = 0) -> CommandResult:
    return CommandResult(command=command, result=ACCEPTED, progress=progress, result_param2=0)


class AckingApp:
    """Test application around a CommandServer: records each CommandRequest and, if ``answer``, acks
    it at once with ``result`` / ``progress``."""

    def __init__(self, server: CommandServer, *, answer: bool = True, result: int = ACCEPTED,
                 progress: int = 0, result_param2: int = 0) -> None:
        self.server = server
        self.answer = answer
        self.result = result
        self.progress = progress
        self.result_param2 = result_param2
        self.requests: list[CommandRequest] = []

    def handle(self, frame: Frame, now_s: float) -> Output:
        out = self.server.handle(frame, now_s)
        for ev in out.events:
            if isinstance(ev, CommandRequest):
                self.requests.append(ev)
                if self.answer:
                    out.extend(self.server.ack(ev, self.result, now_s, progress=self.progress,
                                               result_param2=self.result_param2))
        return out


def make_pair(*, target_system: int = 1, answer: bool = True, result: int = ACCEPTED, progress: int = 0,
              result_param2: int = 0) -> tuple[ConnectionPair, AckingApp, CommandClient]:
    """Vehicle 1/1 (side "a") with an AckingApp; GCS 255/190 (side "b") with a CommandClient."""
    server = CommandServer(sysid=1, compid=1)
    app = AckingApp(server, answer=answer, result=result, progress=progress, result_param2=result_param2)
    client = CommandClient(sysid=255, compid=190, target_system=target_system, target_component=1)
    pair = ConnectionPair(Endpoint(codec=Codec(sysid=1, compid=1), services=[app]),
                          Endpoint(codec=Codec(sysid=255, compid=190), services=[client]))
    return pair, app, client


def received(pair: ConnectionPair, side: str, name: str) -> list[Frame]:
    return [f for f in pair.sides[side].received if f.name == name]


def frame_of(msg: MAVLinkMessage, *, sysid: int = 255, compid: int = 190) -> Frame:
    """Encode ``msg`` from sysid/compid and decode it again, as a receiver would see it."""
    codec = Codec(sysid=sysid, compid=compid)
    (frame,) = codec.decode(codec.encode(msg))
    return frame


def command_long(command: int, params: tuple[float, ...] = ARM_PARAMS, *, target: tuple[int, int] = (1, 1),
                 confirmation: int = 0) -> MAVLinkMessage:
    return mav.MAVLink_command_long_message(target[0], target[1], command, confirmation, *params)


# --- over the pair ------------------------------------------------------------------------------


def test_one_command_gets_exactly_one_ack() -> None:
    pair, app, client = make_pair()
    pair.send("b", client.send(ARM, ARM_PARAMS, 0.0))
    assert client.pending == (ARM,)
    pair.pump(0.0)

    assert pair.sides["a"].events == [CommandRequest(command=ARM, params=ARM_PARAMS, src_system=255,
                                                     src_component=190, confirmation=0)]
    assert pair.sides["b"].events == [accepted(ARM)]
    assert client.pending == ()
    # Nothing more happens later: no resend, no second ACK.
    for t in (0.5, 1.0, 2.0, 5.0):
        pair.poll(t)
    assert len(received(pair, "a", "COMMAND_LONG")) == 1
    assert len(received(pair, "b", "COMMAND_ACK")) == 1
    assert len(pair.sides["b"].events) == 1


def test_ack_is_addressed_to_the_requester_and_echoes_the_command() -> None:
    pair, _app, client = make_pair(result=DENIED, result_param2=7)
    pair.send("b", client.send(ARM, ARM_PARAMS, 0.0))
    pair.pump(0.0)
    (ack,) = received(pair, "b", "COMMAND_ACK")
    assert (ack.src_system, ack.src_component) == (1, 1)
    assert (ack.msg.target_system, ack.msg.target_component) == (255, 190)
    assert (ack.msg.command, ack.msg.result, ack.msg.result_param2) == (ARM, DENIED, 7)
    assert pair.sides["b"].events == [CommandResult(command=ARM, result=DENIED, progress=0, result_param2=7)]


def test_retry_after_lost_ack_gets_the_same_ack_without_a_second_execution() -> None:
    pair, app, client = make_pair()
    dropped: list[MAVLinkMessage] = []

    def drop_first_ack(to_side: str, msg: MAVLinkMessage) -> bool:
        if to_side == "b" and msg.get_type() == "COMMAND_ACK" and not dropped:
            dropped.append(msg)
            return True
        return False

    pair.drop = drop_first_ack
    pair.send("b", client.send(ARM, ARM_PARAMS, 0.0))
    pair.pump(0.0)
    assert len(dropped) == 1
    assert pair.sides["b"].events == []
    assert client.pending == (ARM,)

    pair.poll(0.49)  # not yet overdue
    assert len(received(pair, "a", "COMMAND_LONG")) == 1

    pair.poll(0.5)  # overdue: resent with confirmation 1, answered with the remembered ACK
    longs = received(pair, "a", "COMMAND_LONG")
    assert [f.msg.confirmation for f in longs] == [0, 1]
    assert len(app.requests) == 1
    assert [type(e) for e in pair.sides["a"].events] == [CommandRequest]
    (ack,) = received(pair, "b", "COMMAND_ACK")
    assert (ack.msg.command, ack.msg.result, ack.msg.target_system, ack.msg.target_component) == (
        ARM, ACCEPTED, 255, 190)
    assert (dropped[0].command, dropped[0].result) == (ack.msg.command, ack.msg.result)
    assert pair.sides["b"].events == [accepted(ARM)]
    assert client.pending == ()


def test_in_progress_then_final_result() -> None:
    pair, app, client = make_pair(result=IN_PROGRESS, progress=30)
    pair.send("b", client.send(TAKEOFF, (NAN,) * 7, 0.0))
    pair.pump(0.0)
    assert pair.sides["b"].events == [CommandProgress(command=TAKEOFF, progress=30)]
    assert client.pending == (TAKEOFF,)

    # A second progress report at 0.4 s restarts the 0.5 s timeout: nothing is resent at 0.7 s.
    (req,) = app.requests
    pair.send("a", app.server.ack(req, IN_PROGRESS, 0.4, progress=60))
    pair.pump(0.4)
    pair.poll(0.7)
    assert len(received(pair, "a", "COMMAND_LONG")) == 1

    pair.send("a", app.server.ack(req, ACCEPTED, 0.8, progress=100))
    pair.pump(0.8)
    assert pair.sides["b"].events == [
        CommandProgress(command=TAKEOFF, progress=30),
        CommandProgress(command=TAKEOFF, progress=60),
        CommandResult(command=TAKEOFF, result=ACCEPTED, progress=100, result_param2=0),
    ]
    assert client.pending == ()
    assert len(app.requests) == 1


def test_in_progress_without_a_further_ack_times_out_without_resending() -> None:
    pair, _app, client = make_pair(result=IN_PROGRESS, progress=10)
    pair.send("b", client.send(TAKEOFF, (NAN,) * 7, 0.0))
    pair.pump(0.0)
    pair.poll(0.49)
    assert client.pending == (TAKEOFF,)
    pair.poll(0.5)
    assert pair.sides["b"].events == [CommandProgress(command=TAKEOFF, progress=10),
                                      CommandTimeout(command=TAKEOFF)]
    assert len(received(pair, "a", "COMMAND_LONG")) == 1
    assert client.pending == ()


def test_silent_server_means_four_sends_then_timeout() -> None:
    pair, app, client = make_pair(answer=False)
    pair.send("b", client.send(ARM, ARM_PARAMS, 0.0))
    pair.pump(0.0)
    for t in (0.5, 1.0, 1.5):
        pair.poll(t)
        assert pair.sides["b"].events == []
    pair.poll(2.0)
    assert pair.sides["b"].events == [CommandTimeout(command=ARM)]
    assert client.pending == ()
    pair.poll(3.0)  # nothing after the timeout

    longs = received(pair, "a", "COMMAND_LONG")
    assert len(longs) == 4
    assert [f.msg.confirmation for f in longs] == [0, 1, 2, 3]
    assert received(pair, "b", "COMMAND_ACK") == []
    # The three retries arrived while the first copy was still pending: the app saw the command once.
    assert len(app.requests) == 1
    assert pair.sides["b"].events == [CommandTimeout(command=ARM)]


def test_nan_params_are_preserved_and_deduplicated() -> None:
    pair, app, client = make_pair()
    acks_to_gcs = 0

    def drop_first_ack(to_side: str, msg: MAVLinkMessage) -> bool:
        nonlocal acks_to_gcs
        if to_side == "b" and msg.get_type() == "COMMAND_ACK":
            acks_to_gcs += 1
            return acks_to_gcs == 1
        return False

    pair.drop = drop_first_ack
    pair.send("b", client.send(TAKEOFF, (NAN,) * 7, 0.0))
    pair.pump(0.0)
    pair.poll(0.5)
    (req,) = app.requests
    assert req.command == TAKEOFF
    assert len(req.params) == 7
    assert all(math.isnan(p) for p in req.params)
    assert acks_to_gcs == 2  # the retry (NaN params != NaN params) was still recognised as a retry
    assert pair.sides["b"].events == [CommandResult(command=TAKEOFF, result=ACCEPTED, progress=0,
                                                    result_param2=0)]


def test_command_int_fields_reach_the_server() -> None:
    pair, app, client = make_pair()
    reposition = mav.MAV_CMD_DO_REPOSITION  # 192
    frame = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # 6
    pair.send("b", client.send(reposition, (-1.0, 1.0, 0.0, NAN, 372939000, 1269754000, 25.5), 0.0,
                               use_int=True, frame=frame))
    pair.pump(0.0)
    (wire,) = received(pair, "a", "COMMAND_INT")
    assert (wire.msg.x, wire.msg.y, wire.msg.frame) == (372939000, 1269754000, 6)
    (req,) = app.requests
    assert (req.command, req.is_int, req.frame, req.x, req.y, req.confirmation) == (
        192, True, 6, 372939000, 1269754000, 0)
    assert req.params[:3] == (-1.0, 1.0, 0.0)
    assert math.isnan(req.params[3])
    assert req.params[4:] == (372939000.0, 1269754000.0, 25.5)
    assert (req.src_system, req.src_component) == (255, 190)
    assert pair.sides["b"].events == [accepted(192)]


def test_command_for_another_system_is_ignored() -> None:
    pair, app, client = make_pair(target_system=2)
    pair.send("b", client.send(ARM, ARM_PARAMS, 0.0))
    pair.pump(0.0)
    assert app.requests == []
    assert pair.sides["a"].events == []
    assert received(pair, "b", "COMMAND_ACK") == []
    assert len(received(pair, "a", "COMMAND_LONG")) == 1  # it did arrive


# --- CommandServer alone ------------------------------------------------------------------------


@pytest.mark.parametrize("target", [(2, 1), (1, 2), (0, 2), (2, 0)])
def test_server_ignores_commands_not_addressed_to_it(target: tuple[int, int]) -> None:
    server = CommandServer(sysid=1, compid=1)
    out = server.handle(frame_of(command_long(ARM, target=target)), 0.0)
    assert (out.messages, out.events) == ([], [])


@pytest.mark.parametrize("target", [(0, 0), (1, 0), (0, 1)])
def test_server_accepts_broadcast(target: tuple[int, int]) -> None:
    server = CommandServer(sysid=1, compid=1)
    out = server.handle(frame_of(command_long(ARM, target=target), sysid=42, compid=7), 0.0)
    assert out.messages == []
    assert out.events == [CommandRequest(command=ARM, params=ARM_PARAMS, src_system=42, src_component=7,
                                         confirmation=0)]
    (ack,) = server.ack(out.events[0], ACCEPTED, 0.0).messages
    assert (ack.target_system, ack.target_component, ack.command, ack.result) == (42, 7, ARM, ACCEPTED)


def test_server_ignores_other_messages() -> None:
    server = CommandServer(sysid=1, compid=1)
    hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    out = server.handle(frame_of(hb), 0.0)
    assert (out.messages, out.events) == ([], [])


def test_server_pending_retry_gives_nothing_then_answered_retry_gives_the_ack() -> None:
    server = CommandServer(sysid=1, compid=1)
    (req,) = server.handle(frame_of(command_long(ARM)), 0.0).events
    out = server.handle(frame_of(command_long(ARM, confirmation=1)), 0.5)
    assert (out.messages, out.events) == ([], [])
    (ack,) = server.ack(req, ACCEPTED, 0.6).messages
    out = server.handle(frame_of(command_long(ARM, confirmation=2)), 1.0)
    assert out.events == []
    assert out.messages == [ack]


def test_server_same_command_after_the_window_is_a_new_command() -> None:
    server = CommandServer(sysid=1, compid=1, dedupe_window_s=3.0)
    (req,) = server.handle(frame_of(command_long(ARM)), 0.0).events
    server.ack(req, ACCEPTED, 0.0)
    out = server.handle(frame_of(command_long(ARM, confirmation=1)), 3.0)  # 3.0 s after the first: a retry
    assert (len(out.messages), out.events) == (1, [])
    out = server.handle(frame_of(command_long(ARM, confirmation=2)), 3.01)
    assert out.messages == []
    assert out.events == [CommandRequest(command=ARM, params=ARM_PARAMS, src_system=255, src_component=190,
                                         confirmation=2)]


def test_server_confirmation_zero_is_always_a_new_command() -> None:
    """A client that sends the same command again with confirmation 0 means it (MAVLink: 0 = first
    transmission): e.g. a second REQUEST_MESSAGE must send the message again."""
    server = CommandServer(sysid=1, compid=1, dedupe_window_s=3.0)
    (req,) = server.handle(frame_of(command_long(ARM)), 0.0).events
    server.ack(req, ACCEPTED, 0.0)
    out = server.handle(frame_of(command_long(ARM)), 0.5)
    assert out.messages == [] and len(out.events) == 1 and out.events[0].confirmation == 0


def test_server_pending_command_copy_after_the_window_is_a_new_command() -> None:
    server = CommandServer(sysid=1, compid=1, dedupe_window_s=3.0)
    (first,) = server.handle(frame_of(command_long(ARM)), 0.0).events
    assert server.handle(frame_of(command_long(ARM, confirmation=1)), 2.9).events == []
    (second,) = server.handle(frame_of(command_long(ARM)), 3.5).events
    assert second == CommandRequest(command=ARM, params=ARM_PARAMS, src_system=255, src_component=190,
                                    confirmation=0)
    # Both copies are answered; the late answer to the first one is still sent to the requester.
    (a1,) = server.ack(first, DENIED, 3.6).messages
    (a2,) = server.ack(second, ACCEPTED, 3.7).messages
    assert [(a.result, a.target_system, a.target_component) for a in (a1, a2)] == [
        (DENIED, 255, 190), (ACCEPTED, 255, 190)]
    assert server.handle(frame_of(command_long(ARM, confirmation=1)), 4.0).messages == [a2]


def test_server_different_params_or_source_is_a_new_command() -> None:
    server = CommandServer(sysid=1, compid=1)
    (req,) = server.handle(frame_of(command_long(ARM)), 0.0).events
    server.ack(req, ACCEPTED, 0.0)
    disarm = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    (disarm_req,) = server.handle(frame_of(command_long(ARM, disarm)), 0.5).events
    assert disarm_req.params == disarm
    (other_src,) = server.handle(frame_of(command_long(ARM), sysid=254), 0.6).events
    assert (other_src.src_system, other_src.src_component) == (254, 190)


def test_server_refuses_a_second_final_ack() -> None:
    server = CommandServer(sysid=1, compid=1)
    (req,) = server.handle(frame_of(command_long(ARM)), 0.0).events
    server.ack(req, ACCEPTED, 0.0)
    with pytest.raises(LocalProtocolError):
        server.ack(req, DENIED, 0.1)


def test_server_retry_while_in_progress_gets_the_progress_ack() -> None:
    server = CommandServer(sysid=1, compid=1)
    (req,) = server.handle(frame_of(command_long(TAKEOFF, (NAN,) * 7)), 0.0).events
    (progress_ack,) = server.ack(req, IN_PROGRESS, 0.0, progress=40).messages
    assert (progress_ack.result, progress_ack.progress) == (IN_PROGRESS, 40)
    assert server.handle(frame_of(command_long(TAKEOFF, (NAN,) * 7, confirmation=1)), 0.5).messages == [
        progress_ack]
    (final,) = server.ack(req, ACCEPTED, 1.0).messages
    assert server.handle(frame_of(command_long(TAKEOFF, (NAN,) * 7, confirmation=2)), 1.5).messages == [final]


# --- CommandClient alone ------------------------------------------------------------------------


def ack_msg(command: int, result: int, *, target: tuple[int, int] = (255, 190)) -> MAVLinkMessage:
    return mav.MAVLink_command_ack_message(command, result, 0, 0, target[0], target[1])


def test_client_ignores_acks_from_others_and_for_other_commands() -> None:
    client = CommandClient(sysid=255, compid=190, target_system=1, target_component=1)
    client.send(ARM, ARM_PARAMS, 0.0)
    for frame in (
        frame_of(ack_msg(ARM, ACCEPTED), sysid=2, compid=1),  # another vehicle
        frame_of(ack_msg(ARM, ACCEPTED), sysid=1, compid=100),  # another component of the vehicle
        frame_of(ack_msg(TAKEOFF, ACCEPTED), sysid=1, compid=1),  # a command we did not send
        frame_of(ack_msg(ARM, ACCEPTED, target=(254, 190)), sysid=1, compid=1),  # for another GCS
    ):
        out = client.handle(frame, 0.1)
        assert (out.messages, out.events) == ([], [])
    assert client.pending == (ARM,)
    out = client.handle(frame_of(ack_msg(ARM, DENIED), sysid=1, compid=1), 0.2)
    assert out.events == [CommandResult(command=ARM, result=DENIED, progress=0, result_param2=0)]
    assert client.pending == ()


def test_client_tracks_several_commands_and_refuses_a_duplicate() -> None:
    client = CommandClient(sysid=255, compid=190, target_system=1, target_component=1)
    client.send(ARM, ARM_PARAMS, 0.0)
    client.send(TAKEOFF, (NAN,) * 7, 0.1)
    assert client.pending == (ARM, TAKEOFF)
    with pytest.raises(LocalProtocolError):
        client.send(ARM, ARM_PARAMS, 0.2)
    out = client.poll(0.5)  # only ARM is overdue
    assert [(m.command, m.confirmation) for m in out.messages] == [(ARM, 1)]


def test_client_sends_command_long_fields() -> None:
    client = CommandClient(sysid=255, compid=190, target_system=1, target_component=1)
    (msg,) = client.send(ARM, (1.0, 21196.0, NAN, 0.0, 0.0, 0.0, 0.0), 0.0).messages
    assert msg.get_type() == "COMMAND_LONG"
    assert (msg.target_system, msg.target_component, msg.command, msg.confirmation) == (1, 1, ARM, 0)
    assert (msg.param1, msg.param2) == (1.0, 21196.0)
    assert math.isnan(msg.param3)


@pytest.mark.parametrize("params", [(1.0,) * 6, (1.0, 0, 0, 0, 1.5, 0, 0), (1.0, 0, 0, 0, NAN, 0, 0),
                                    (1.0, 0, 0, 0, 2**31, 0, 0)])
def test_client_rejects_bad_params(params: tuple[float, ...]) -> None:
    client = CommandClient(sysid=255, compid=190, target_system=1, target_component=1)
    with pytest.raises(LocalProtocolError):
        client.send(192, params, 0.0, use_int=True, frame=6)
    assert client.pending == ()
