"""The HIL bridge without sockets: lockstep table, message contents, motor order, bad input, GCS side."""

from __future__ import annotations

import math

import numpy as np
import pytest

from link.codec import Codec
from link.dialect import mav
from link.params import REAL32
from sim_vehicle.hil.motors import PX4_TO_ROTOR, motor_command
from sim_vehicle.hil.simulator.bridge import BRIDGE_COMPID, Bridge, BridgeConfig, HilError, Phase
from sim_vehicle.physics.airframes import IRIS, MAMBO
from sim_vehicle.physics.params import Q_L, Q_LP, Plant
from sim_vehicle.physics.sensors import isa_pressure_hpa

HOME = (37.2939, 126.9754, 60.0)


class FC:
    """A PX4-convention flight controller in memory: decodes what the bridge sends, answers HIL_SENSOR."""

    def __init__(self, bridge: Bridge, sysid: int = 1) -> None:
        self.b = bridge
        self.codec = Codec(sysid=sysid, compid=1)
        self.msgs: list = []
        bridge.fc_connected("mem")

    def feed(self, frames: list[bytes]) -> list:
        new = [f.msg for f in self.codec.decode(b"".join(frames))]
        self.msgs.extend(new)
        return new

    def step(self) -> list:
        out = self.b.step(0.0)
        return self.feed(out.to_fc)

    def send(self, msg, wall_s: float = 0.0):
        return self.b.receive_fc(self.codec.encode(msg), wall_s)

    def reply(self, controls=(0.0, 0.0, 0.0, 0.0), mode: int = 1, t: int | None = None, wall_s: float = 0.0):
        c = list(controls) + [0.0] * (16 - len(controls))
        return self.send(mav.MAVLink_hil_actuator_controls_message(self.b.time_usec if t is None else t, c, mode, 1),
                         wall_s)

    def fly(self, n: int, controls, mode: int = 129) -> list:
        got = []
        for _ in range(n):
            self.reply(controls, mode)
            got.extend(self.step())
        return got


def _of(msgs, name: str) -> list:
    return [m for m in msgs if m.get_type() == name]


def test_free_run_then_lockstep_table() -> None:
    b = Bridge(BridgeConfig())
    assert b.phase is Phase.NO_FC and not b.ready
    fc = FC(b)
    for _ in range(5):
        assert b.ready
        fc.step()
    sensors = _of(fc.msgs, "HIL_SENSOR")
    assert [m.time_usec for m in sensors] == [4000, 8000, 12000, 16000, 20000]
    assert all(m.fields_updated == 0x1BFF and m.id == 0 for m in sensors)
    fc.reply(t=4000)  # answers an old free-run sensor: lockstep, but stale
    assert b.phase is Phase.LOCKSTEP and not b.ready and b.stats.stale_replies == 1
    with pytest.raises(HilError, match="waiting for HIL_ACTUATOR_CONTROLS"):
        b.step(0.0)
    fc.reply()  # the reply to the last one
    assert b.ready
    fc.step()
    assert not b.ready and b.time_usec == 24000
    fc.reply()
    fc.reply()  # a second reply to the same sensor: no second step
    assert b.stats.extra_replies == 1
    fc.step()
    assert not b.ready
    b.fc_disconnected()
    assert b.phase is Phase.NO_FC and not b.ready
    FC(b)  # a new controller: free-run again, the clock carries on
    assert b.ready and b.phase is Phase.FREE_RUN
    assert _of(fc.step(), "HIL_SENSOR")[0].time_usec == 32000


def test_sensors_at_rest() -> None:
    b = Bridge(BridgeConfig(utc_start_usec=1_700_000_000_000_000))
    fc = FC(b)
    for _ in range(1500):  # 6 s: the GPS's first fix comes at 5 s
        fc.step()
    s = _of(fc.msgs, "HIL_SENSOR")
    z = np.array([m.zacc for m in s])
    assert z.mean() == pytest.approx(-9.80665, abs=0.1)  # white noise averages out; the bias (σ 0.02) stays
    assert np.mean([m.abs_pressure for m in s]) == pytest.approx(isa_pressure_hpa(60.0), abs=0.01)
    assert np.mean([m.temperature for m in s]) == pytest.approx(15.0 - 0.39, abs=0.02)
    mag = np.array([[m.xmag, m.ymag, m.zmag] for m in s])
    assert np.linalg.norm(mag.mean(axis=0)) == pytest.approx(0.51, abs=0.005)
    gps = _of(fc.msgs, "HIL_GPS")
    assert len(gps) == 11  # none before the first fix (no warning from PX4), then 10 Hz
    assert [g.time_usec - 1_700_000_000_000_000 for g in gps] == [5_000_000 + 100_000 * i for i in range(11)]
    assert all(g.fix_type == 3 and g.eph == 30 and g.satellites_visible == 10 for g in gps)
    # within 3σ of the slow error (0.3 m horizontal, 0.45 m vertical): 100e-7 deg ≈ 1.1 m of latitude
    assert np.mean([g.lat for g in gps]) == pytest.approx(HOME[0] * 1e7, abs=100)
    assert np.mean([g.lon for g in gps]) == pytest.approx(HOME[1] * 1e7, abs=120)
    assert np.mean([g.alt for g in gps]) == pytest.approx(60_000, abs=1500)


def test_state_quaternion_interval() -> None:
    b = Bridge(BridgeConfig())
    fc = FC(b)
    ack = fc.feed(fc.send(mav.MAVLink_command_long_message(0, 0, 511, 0, 115, 5000, 0, 0, 0, 0, 0)).to_fc)
    assert ack[0].get_type() == "COMMAND_ACK" and ack[0].result == mav.MAV_RESULT_ACCEPTED
    for _ in range(250):
        fc.step()
    st = _of(fc.msgs, "HIL_STATE_QUATERNION")
    assert len(st) == 200
    assert st[0].attitude_quaternion == pytest.approx([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])  # east
    assert st[0].zacc == pytest.approx(-1000, abs=1)  # mG
    fc.feed(fc.send(mav.MAVLink_command_long_message(0, 0, 511, 0, 115, -1, 0, 0, 0, 0, 0)).to_fc)
    assert not _of([m for _ in range(50) for m in fc.step()], "HIL_STATE_QUATERNION")
    ack = fc.feed(fc.send(mav.MAVLink_command_long_message(0, 0, 511, 0, 33, 5000, 0, 0, 0, 0, 0)).to_fc)
    assert ack[0].result == mav.MAV_RESULT_UNSUPPORTED


@pytest.mark.parametrize(("motor", "signs"), [(1, (-1, 1, 1)), (2, (1, -1, 1)), (3, (1, 1, -1)), (4, (-1, -1, -1))])
def test_single_motor_rolls_pitches_yaws_the_px4_way(motor: int, signs: tuple[int, int, int]) -> None:
    """PX4 quad-X: 1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW. A rotor lifts its side
    (roll FRD +: right down) and end (pitch FRD +: nose up); a CCW rotor yaws the body clockwise (FRD z +)."""
    b = Bridge(BridgeConfig())
    fc = FC(b)
    fc.fly(75, (1.0,) * 4)  # airborne first: on the ground only yaw could move
    assert b.plant.x[2] > 0.2
    c = [0.0] * 4
    c[motor - 1] = 1.0
    gyro = np.array([[m.xgyro, m.ygyro, m.zgyro] for m in _of(fc.fly(25, c), "HIL_SENSOR")])
    assert tuple(np.sign(gyro[-5:].mean(axis=0))) == signs
    assert np.abs(gyro[-5:].mean(axis=0)).min() > 0.05


def test_motor_mapping_and_thrust_law() -> None:
    cmd = motor_command([0.25, 0.5, 0.75, 1.0], 129, 1000.0)
    assert cmd.armed and not cmd.clamped
    np.testing.assert_allclose(cmd.w_sq, [0.5e6, 1.0e6, 0.25e6, 0.75e6])  # PX4 1 FR->3, 2 RL->1, 3 FL->4, 4 RR->2
    assert PX4_TO_ROTOR == (2, 0, 3, 1)
    assert not motor_command([1.0] * 4, 1, 1000.0).w_sq.any()  # disarmed: stopped
    clamped = motor_command([1.5, -0.2, 0.0, 0.0], 129, 1000.0)
    assert clamped.clamped and clamped.w_sq[2] == 1e6 and clamped.w_sq[0] == 0.0
    assert motor_command([math.nan, 0, 0, 0], 129, 1000.0).refused


def test_disarmed_and_bad_controls_never_reach_the_plant(caplog: pytest.LogCaptureFixture) -> None:
    b = Bridge(BridgeConfig())
    fc = FC(b)
    fc.fly(50, (1.0,) * 4, mode=1)  # full controls but disarmed
    assert b.plant.x[2] == 0.0 and not b.w_sq.any()
    fc.fly(20, (0.8,) * 4)
    held = b.w_sq.copy()
    fc.fly(10, (math.nan, 0.5, math.inf, 0.5))
    assert b.stats.refused_controls == 10 and np.array_equal(b.w_sq, held)
    fc.fly(10, (1.5, 1.5, -3.0, 1.5))
    assert b.stats.clamped_controls == 10 and b.w_sq.max() == pytest.approx(MAMBO.omega_max**2)
    assert np.isfinite(b.plant.x).all()
    assert "non-finite motor controls" in caplog.text and "outside [0, 1] clamped" in caplog.text


def test_garbage_on_the_link_is_counted_and_skipped() -> None:
    b = Bridge(BridgeConfig())
    fc = FC(b)
    fc.step()
    good = fc.codec.encode(mav.MAVLink_hil_actuator_controls_message(b.time_usec, [0.0] * 16, 1, 1))
    bad = bytearray(fc.codec.encode(mav.MAVLink_heartbeat_message(0, 12, 0, 0, 0, 3)))
    bad[-1] ^= 0xFF  # CRC broken
    b.receive_fc(b"\x00garbage\xfd\x01garbage" + bytes(bad), 0.0)
    assert b.stats.replies == 0
    b.receive_fc(good[:7], 0.0)
    b.receive_fc(good[7:], 0.0)  # a frame split across reads
    assert b.garbage >= 1 and b.ready and b.stats.replies == 1


def _run(seed: int, n: int = 300) -> list[bytes]:
    b = Bridge(BridgeConfig(seed=seed))
    fc = FC(b)
    fc.send(mav.MAVLink_command_long_message(0, 0, 511, 0, 115, 5000, 0, 0, 0, 0, 0))
    for _ in range(n):
        t = b.time_usec
        fc.reply((0.6, 0.55, 0.6, 0.5) if t > 200_000 else (0.0,) * 4, 129 if t > 200_000 else 1)
        fc.step()
    return [m.get_msgbuf() for m in fc.msgs if m.get_type() in ("HIL_SENSOR", "HIL_STATE_QUATERNION")]


def test_same_seed_same_replies_same_bytes() -> None:
    a, b, c = _run(4), _run(4), _run(5)
    assert len(a) == 300 + 240 and a == b
    assert a != c


def test_gcs_heartbeat_sysid_gust_and_wind_params() -> None:
    b = Bridge(BridgeConfig())
    fc = FC(b, sysid=7)
    gcs = Codec(sysid=255, compid=190)
    hb = gcs.decode(b"".join(b.poll(0.0).to_gcs))[0]
    assert (hb.src_system, hb.src_component, hb.msg.autopilot) == (1, BRIDGE_COMPID, mav.MAV_AUTOPILOT_INVALID)
    assert not b.poll(0.5).to_gcs  # 1 Hz
    fc.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, 0, 3))
    hb = gcs.decode(b"".join(b.poll(1.0).to_gcs))[0]
    assert (hb.src_system, hb.src_component) == (7, BRIDGE_COMPID)
    cmd = mav.MAVLink_command_long_message(7, BRIDGE_COMPID, mav.MAV_CMD_USER_1, 0, 4.0, 4.0, 225.0, 0, math.nan, 0, 0)
    out = [f.msg for f in gcs.decode(b"".join(b.receive_gcs(gcs.encode(cmd), 1.0).to_gcs))]
    assert out[0].get_type() == "COMMAND_ACK" and out[0].result == mav.MAV_RESULT_ACCEPTED
    assert out[1].get_type() == "STATUSTEXT" and "Gust 4.0-4.0" in out[1].text
    wind = []
    for _ in range(25):
        wind += [f.msg for f in gcs.decode(b"".join(b.step(1.0).to_gcs))]
    assert [m.get_type() for m in wind] == ["WIND_COV", "HIL_STATE_QUATERNION"]  # 10 Hz: wind and ground truth
    assert (wind[0].wind_x, wind[0].wind_y) == pytest.approx((4 / math.sqrt(2), 4 / math.sqrt(2)), abs=1e-5)
    assert wind[1].time_usec == wind[0].time_usec == b.time_usec
    bad = mav.MAVLink_command_long_message(7, BRIDGE_COMPID, mav.MAV_CMD_USER_1, 0, 5.0, 1.0, 0, 0, 0, 0, 0)
    out = [f.msg for f in gcs.decode(b"".join(b.receive_gcs(gcs.encode(bad), 2.0).to_gcs))]
    assert out[0].result == mav.MAV_RESULT_DENIED
    other = mav.MAVLink_command_long_message(7, BRIDGE_COMPID, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0)
    answer = gcs.decode(b"".join(b.receive_gcs(gcs.encode(other), 2.0).to_gcs))[0].msg
    assert answer.result == mav.MAV_RESULT_UNSUPPORTED
    ps = mav.MAVLink_param_set_message(7, BRIDGE_COMPID, b"SIM_WIND_SPD", 3.0, REAL32)
    echo = gcs.decode(b"".join(b.receive_gcs(gcs.encode(ps), 2.0).to_gcs))[0].msg
    assert echo.get_type() == "PARAM_VALUE" and echo.param_value == 3.0
    np.testing.assert_allclose(b.plant.steady_m_s, [0.0, -3.0, 0.0], atol=1e-12)  # from the north: toward south


def test_serial_routing() -> None:
    b = Bridge(BridgeConfig(route=True))
    fc = FC(b)
    gcs = Codec(sysid=255, compid=190)
    up = fc.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, 0, 3))
    up2 = fc.send(mav.MAVLink_attitude_message(1, 0, 0, 0, 0, 0, 0))
    up3 = fc.reply()
    assert len(up.to_gcs) == 1 and len(up2.to_gcs) == 1 and not up3.to_gcs  # HIL traffic stays on the FC link
    to_fc = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    ours = mav.MAVLink_command_long_message(1, BRIDGE_COMPID, mav.MAV_CMD_USER_1, 0, 0, 0, 0, 0, 0, 0, 0)
    assert len(b.receive_gcs(gcs.encode(to_fc), 0.0).to_fc) == 1
    r = b.receive_gcs(gcs.encode(ours), 0.0)
    assert not r.to_fc and r.to_gcs


def test_airframes() -> None:
    q = Plant().vector()
    assert q[Q_LP] == q[Q_L] == MAMBO.l  # the Mambo is symmetric: the pitch arm is its one arm
    qi = Plant(airframe=IRIS).vector()
    assert (qi[Q_L], qi[Q_LP]) == (0.22, 0.13)
    hover = IRIS.m * IRIS.g / (4 * IRIS.b * IRIS.omega_max**2)
    assert hover == pytest.approx(0.52, abs=0.01)
    for c, lifts in ((hover * 1.1, True), (hover * 0.9, False)):
        b = Bridge(BridgeConfig(airframe="iris"))
        FC(b).fly(250, (c,) * 4)
        assert bool(b.plant.x[2] > 0.1) is lifts
    with pytest.raises(HilError, match="unknown airframe"):
        Bridge(BridgeConfig(airframe="x500"))


def test_silent_controller_reported_and_nudged(caplog: pytest.LogCaptureFixture) -> None:
    b = Bridge(BridgeConfig())
    fc = FC(b)
    fc.step()
    fc.reply(wall_s=0.0)
    b.step(0.0)
    assert not b.ready
    b.poll(0.9)
    assert not b.ready and "silent" not in caplog.text
    out = b.poll(1.0)
    assert b.ready and "flight controller silent" in caplog.text and b.stats.silences == 1
    assert any(f.msg.get_type() == "STATUSTEXT" for f in Codec(sysid=9, compid=9).decode(b"".join(out.to_gcs)))
    b.step(1.0)  # the nudge
    b.poll(1.5)
    assert not b.ready
    b.poll(2.0)  # a second nudge: still silent
    b.step(2.0)
    fc.reply(wall_s=3.6)
    assert b.ready and "answering again after 3.6 s" in caplog.text  # since the sensor it stopped at, not a nudge


def test_wind_cov_altitude_is_amsl() -> None:
    """MAVLink's WIND_COV.wind_alt is AMSL: home altitude + height (it was the height above home)."""
    b = Bridge(BridgeConfig(home=(37.2939, 126.9754, 60.0)))
    fc = FC(b)
    winds = []
    for _ in range(30):
        winds += [f.msg for f in Codec(sysid=9, compid=9).decode(b"".join(b.step(0.0).to_gcs))
                  if f.name == "WIND_COV"]
        fc.reply()
    assert winds and all(abs(w.wind_alt - (60.0 + b.plant.x[2])) < 0.05 for w in winds)


def test_ftp_to_the_bridge_is_refused_at_once_and_to_the_autopilot_left_alone() -> None:
    """MAVProxy fetches params over MAVFTP first (an 11 s wait if nobody answers): the bridge NAKs FTP addressed
    to compid 25 like the vehicle does, and never answers FTP meant for another component."""
    from link.ftp import OP_NAK, OP_OPEN_FILE_RO, FtpHeader, build_payload, parse_payload

    b = Bridge(BridgeConfig())
    gcs = Codec(sysid=255, compid=190)
    req = build_payload(FtpHeader(seq=1, session=0, opcode=OP_OPEN_FILE_RO, size=15, req_opcode=0,
                                  burst_complete=0, offset=0, data=b"@PARAM/param.pck"[:15]))
    to_bridge = mav.MAVLink_file_transfer_protocol_message(0, 1, 25, req)
    (reply,) = [f.msg for f in gcs.decode(b"".join(b.receive_gcs(gcs.encode(to_bridge), 0.0).to_gcs))]
    assert reply.get_type() == "FILE_TRANSFER_PROTOCOL" and parse_payload(reply.payload).opcode == OP_NAK
    to_autopilot = mav.MAVLink_file_transfer_protocol_message(0, 1, 1, req)
    assert b.receive_gcs(gcs.encode(to_autopilot), 0.0).to_gcs == []


def test_a_fall_is_reported_when_it_hits_the_ground(caplog: pytest.LogCaptureFixture) -> None:
    """A controller that stops the motors at 2 m (our autopilot restarted mid-flight, disarmed): the plant
    falls and the ground stops it; the bridge says how hard, to its log and to ground stations."""
    b = Bridge(BridgeConfig())
    fc = FC(b)
    b.plant.x[2] = 2.0  # in the air, motors off
    texts = []
    for _ in range(250):
        fc.reply((0.0, 0.0, 0.0, 0.0), mode=1)
        out = b.step(0.0)
        texts += [f.msg.text for f in Codec(sysid=9, compid=9).decode(b"".join(out.to_gcs)) if f.name == "STATUSTEXT"]
    assert b.plant.x[2] == 0.0 and b.stats.hard_touchdowns == 1
    (text,) = texts
    speed = float(text.removeprefix("HIL: hit the ground at ").removesuffix(" m/s"))
    assert 5.0 < speed < 6.3, text  # free fall from 2 m: √(2·g·2 m) = 6.3 m/s, less the drag
    assert "hit the ground at" in caplog.text
