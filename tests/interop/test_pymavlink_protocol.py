"""The vehicle against a plain pymavlink client: one test per docs/clients.md §3 A–F item that plain
pymavlink can observe, plus the docs/architecture.md extras (gust command, WIND_COV, CTL telemetry, law
switching).

Two vehicle processes serve the whole module, to keep it short: ``TestOnGround`` (speed 4, never flies)
and ``TestInFlight`` (speed 5, tests run in file order and each leaves the vehicle in the state the next
expects: hovering, or landed and disarmed). Rates are measured in simulation time (``time_boot_ms`` /
``time_usec`` of the messages), never in wall time.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Iterator
from typing import Any

import pytest

from tests.interop.mavclient import (
    AUTO_LAND,
    AUTO_LOITER,
    AUTO_MISSION,
    AUTO_TAKEOFF,
    GCS_COMPID,
    GCS_SYSID,
    HOME_ALT_M,
    HOVER_U1_N,
    IN_AIR,
    LANDING,
    NAN,
    ON_GROUND,
    POSCTL,
    TAKEOFF,
    VEH_COMPID,
    VEH_SYSID,
    Client,
    bytewise_int32,
    gaps_s,
    int32_bytewise,
    mavlink,
    rate_hz,
    same_f32,
    start_vehicle,
)

pytestmark = pytest.mark.timeout(90)

HOME_LAT_E7, HOME_LON_E7 = 372939000, 1269754000
ACCEPTED, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
ARMED_FLAG = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
CUSTOM_FLAG = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
REAL32, INT32 = mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT32
CMD = mavlink  # MAV_CMD_* live in the dialect module
GROUND_SPEED = 5.0  # vehicle speed of both fixtures (x real time)
CTL_LAW_INDEX = 37  # "law" in the CTL layout (sim_vehicle/vehicle/telemetry.py CTL_LAYOUT)


@pytest.fixture(scope="class")
def ground(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Client]:
    vp = start_vehicle(tmp_path_factory.mktemp("ground"), speed=str(GROUND_SPEED))
    c = Client(vp.port)
    try:
        c.connect()
        yield c
    finally:
        c.close()
        rc = vp.stop()
        assert rc in (0, -15), f"vehicle exited with {rc}:\n{vp.log()[-2000:]}"


@pytest.fixture(scope="class")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Client]:
    vp = start_vehicle(tmp_path_factory.mktemp("flight"), speed=str(GROUND_SPEED))
    c = Client(vp.port)
    try:
        c.connect()
        yield c
    finally:
        c.close()
        rc = vp.stop()
        assert rc in (0, -15), f"vehicle exited with {rc}:\n{vp.log()[-2000:]}"


def _ack_result(c: Client, command: int, *params: float) -> int:
    return int(c.command(command, *params).result)


# ====================================================================================== on the ground
class TestOnGround:
    # ------------------------------------------------------------------ §3A link and HEARTBEAT
    def test_a1_a3_heartbeat_identity_at_boot(self, ground: Client) -> None:
        hb = ground.heartbeat()
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (VEH_SYSID, VEH_COMPID)
        assert hb.type == mavlink.MAV_TYPE_QUADROTOR == 2
        assert hb.autopilot == mavlink.MAV_AUTOPILOT_PX4 == 12
        assert hb.base_mode & CUSTOM_FLAG
        assert not hb.base_mode & ARMED_FLAG
        assert hb.custom_mode == AUTO_LOITER == (4 << 16) | (3 << 24)
        assert hb.system_status == mavlink.MAV_STATE_STANDBY

    def test_a2_heartbeat_period_is_1s_of_simulation_time(self, ground: Client) -> None:
        t0 = time.monotonic()
        beats = ground.collect_stamped("HEARTBEAT", 2.4)
        wall = time.monotonic() - t0
        gaps = gaps_s(beats)
        assert len(gaps) >= 8, f"only {len(beats)} heartbeats in {wall:.1f} s wall at {GROUND_SPEED}x"
        assert all(0.9 <= g <= 1.1 for g in gaps), f"heartbeat gaps (sim s): {gaps}"
        # and per wall time x speed: about one per simulated second
        assert 0.7 <= len(beats) / (wall * GROUND_SPEED) <= 1.3

    def test_a4_mavlink2_framing_with_extension_fields(self, ground: Client) -> None:
        hb = ground.heartbeat()
        assert hb.get_msgbuf()[0] == 0xFD, "HEARTBEAT not in MAVLink 2 framing"
        ack = ground.command(12345)
        assert ack.get_msgbuf()[0] == 0xFD
        assert (ack.target_system, ack.target_component) == (GCS_SYSID, GCS_COMPID)  # an extension field
        mc = ground.expect("MISSION_CURRENT", timeout=3.0)
        assert mc.get_msgbuf()[0] == 0xFD and hasattr(mc, "mission_state")

    # ------------------------------------------------------------------ §3B telemetry
    def test_b5_sys_status_health_bits(self, ground: Client) -> None:
        stamped = ground.collect_stamped("SYS_STATUS", 0.8)
        assert len(stamped) >= 3 and all(g <= 1.1 for g in gaps_s(stamped)), (
            f"SYS_STATUS gaps {gaps_s(stamped)}"
        )
        st = stamped[-1][0]
        want = {"GPS": 32, "3D_GYRO": 1, "3D_ACCEL": 2, "3D_MAG": 4}  # B-5
        for name, bit in want.items():
            assert st.onboard_control_sensors_present & bit, f"{name} not present"
            assert st.onboard_control_sensors_health & bit, f"{name} not healthy"
        # F-32: no fence stored, so no geofence present or enabled, but healthy (no breach: MAVProxy stays quiet)
        assert not st.onboard_control_sensors_present & 0x100000 and not st.onboard_control_sensors_enabled & 0x100000
        assert st.onboard_control_sensors_health & 0x100000
        assert st.onboard_control_sensors_health & 0x10000000, "PREARM_CHECK not in health (not armable)"

    def test_b6_home_position_streamed_and_on_request(self, ground: Client) -> None:
        home = ground.expect("HOME_POSITION", timeout=3.0, what="streamed HOME_POSITION")
        assert (home.latitude, home.longitude, home.altitude) == (HOME_LAT_E7, HOME_LON_E7, 60000)
        # stop the stream, then only REQUEST_MESSAGE(242) can produce it
        assert _ack_result(ground, CMD.MAV_CMD_SET_MESSAGE_INTERVAL, 242, -1) == ACCEPTED
        ground.pump(0.1)
        assert ground.wait_for("HOME_POSITION", timeout=1.0) is None, "HOME_POSITION still streamed"
        ack = ground.command(CMD.MAV_CMD_REQUEST_MESSAGE, 242)
        assert ack.result == ACCEPTED
        home = ground.expect("HOME_POSITION", timeout=0.5, what="HOME_POSITION after REQUEST_MESSAGE")
        assert home.altitude == 60000
        assert _ack_result(ground, CMD.MAV_CMD_SET_MESSAGE_INTERVAL, 242, 0) == ACCEPTED  # default again
        ground.expect("HOME_POSITION", timeout=2.0, what="HOME_POSITION stream back at its default rate")

    def test_b7_b9_position_attitude_gps_streams(self, ground: Client) -> None:
        kinds = ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE", "GPS_RAW_INT")
        msgs = ground.collect(kinds, 1.0)
        got = {k: [m for m in msgs if m.get_type() == k] for k in kinds}
        assert rate_hz(got["GLOBAL_POSITION_INT"]) == pytest.approx(10, rel=0.15)
        assert rate_hz(got["LOCAL_POSITION_NED"]) == pytest.approx(50, rel=0.15)
        assert rate_hz(got["ATTITUDE"]) == pytest.approx(50, rel=0.15)
        gpi = got["GLOBAL_POSITION_INT"][-1]
        assert abs(gpi.lat - HOME_LAT_E7) < 20 and abs(gpi.lon - HOME_LON_E7) < 20  # on the pad: ~1 cm noise
        assert abs(gpi.relative_alt) < 50 and abs(gpi.alt - 60000) < 50
        assert len(got["GPS_RAW_INT"]) >= 3 and got["GPS_RAW_INT"][-1].fix_type == 3  # B-9

    def test_b8_extended_sys_state_and_its_interval(self, ground: Client) -> None:
        ess = ground.expect("EXTENDED_SYS_STATE", timeout=2.0)
        assert ess.landed_state == ON_GROUND
        # MAVSDK's connect sends SET_MESSAGE_INTERVAL(245, 1 s): it must be honoured
        assert _ack_result(ground, CMD.MAV_CMD_SET_MESSAGE_INTERVAL, 245, 1_000_000) == ACCEPTED
        ground.pump(0.05)
        gaps = gaps_s(ground.collect_stamped("EXTENDED_SYS_STATE", 1.1))
        assert len(gaps) >= 3 and all(0.9 <= g <= 1.1 for g in gaps), (
            f"EXTENDED_SYS_STATE gaps (sim s): {gaps}"
        )
        assert _ack_result(ground, CMD.MAV_CMD_SET_MESSAGE_INTERVAL, 245, 0) == ACCEPTED

    def test_b10_autopilot_version_capabilities(self, ground: Client) -> None:
        ack = ground.command(CMD.MAV_CMD_REQUEST_MESSAGE, 148)
        assert ack.result == ACCEPTED
        av = ground.expect("AUTOPILOT_VERSION", timeout=1.0)
        caps = av.capabilities
        for name in (
            "MISSION_INT",
            "MISSION_FLOAT",
            "PARAM_FLOAT",
            "COMMAND_INT",
            "PARAM_ENCODE_BYTEWISE",
            "MAVLINK2",
            "MISSION_FENCE",
            "MISSION_RALLY",
        ):
            bit = getattr(mavlink, f"MAV_PROTOCOL_CAPABILITY_{name}")
            assert caps & bit, f"capability {name} ({bit}) missing from {caps:#x}"
        assert caps & 4  # MISSION_INT, the one MAVSDK cannot do without

    # ------------------------------------------------------------------ §3C commands
    def test_c11_unknown_command_is_unsupported(self, ground: Client) -> None:
        ack = ground.command(12345, 1, 2, 3, 4, 5, 6, 7)
        assert ack.command == 12345 and ack.result == UNSUPPORTED

    def test_c11_exactly_one_ack_per_command_fast_and_addressed(self, ground: Client) -> None:
        cmds = [
            (12345, ()),
            (CMD.MAV_CMD_REQUEST_MESSAGE, (242,)),
            (CMD.MAV_CMD_SET_MESSAGE_INTERVAL, (30, 0)),
            (CMD.MAV_CMD_COMPONENT_ARM_DISARM, (0,)),
            (CMD.MAV_CMD_DO_SET_MODE, (1, 4, 3)),
            (CMD.MAV_CMD_USER_1, (0, 0, 0, 0, 0)),
            (CMD.MAV_CMD_NAV_TAKEOFF, ()),
        ]
        seen: list[Any] = []
        ground.hooks.append(
            lambda m: seen.append((m, time.monotonic())) if m.get_type() == "COMMAND_ACK" else None
        )
        sent: dict[int, float] = {}
        try:
            for cmd, params in cmds:
                sent[cmd] = time.monotonic()
                ground.send_command(cmd, *params)
                ground.pump(0.02)
            ground.pump(0.8)  # 4 s of vehicle time: any late duplicate would show up
        finally:
            ground.hooks.pop()
        for cmd, _ in cmds:
            acks = [(a, t) for a, t in seen if a.command == cmd]
            assert len(acks) == 1, f"command {cmd}: {len(acks)} COMMAND_ACKs"
            a, t = acks[0]
            assert (a.get_srcSystem(), a.get_srcComponent()) == (VEH_SYSID, VEH_COMPID)
            assert (a.target_system, a.target_component) == (GCS_SYSID, GCS_COMPID)
            assert t - sent[cmd] < 0.5, f"command {cmd}: ACK after {t - sent[cmd]:.2f} s"
        # a client retry (same command, confirmation 1) gets the ACK again, once
        ground.send_command(12345, confirmation=0)
        first = ground.expect("COMMAND_ACK", lambda a: a.command == 12345, 1.0)
        ground.send_command(12345, confirmation=1)
        again = ground.expect("COMMAND_ACK", lambda a: a.command == 12345, 1.0)
        assert first.result == again.result == UNSUPPORTED
        assert ground.wait_for("COMMAND_ACK", lambda a: a.command == 12345, 0.5) is None

    def test_c12_nan_params_are_answered_never_crash(self, ground: Client) -> None:
        for cmd in (
            12345,
            CMD.MAV_CMD_SET_MESSAGE_INTERVAL,
            CMD.MAV_CMD_REQUEST_MESSAGE,
            CMD.MAV_CMD_COMPONENT_ARM_DISARM,
            CMD.MAV_CMD_DO_SET_MODE,
            CMD.MAV_CMD_USER_1,
        ):
            ack = ground.command(cmd, *([NAN] * 7))
            assert ack.result != ACCEPTED, f"command {cmd} with all-NaN params was accepted"
        assert not ground.heartbeat().base_mode & ARMED_FLAG
        assert ground.heartbeat().custom_mode == AUTO_LOITER

    def test_c13_a3_arm_disarm_and_heartbeat_state(self, ground: Client) -> None:
        ack = ground.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == ACCEPTED
        hb = ground.wait_armed(True, timeout=1.5)
        assert hb.system_status == mavlink.MAV_STATE_ACTIVE
        assert hb.custom_mode == AUTO_LOITER  # hold is fine armed on the ground (docs/architecture.md)
        assert ground.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED  # idempotent
        assert ground.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == ACCEPTED
        hb = ground.wait_armed(False, timeout=1.5)
        assert hb.system_status == mavlink.MAV_STATE_STANDBY
        assert ground.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 7).result == DENIED  # neither 0 nor 1

    def test_c14_takeoff_disarmed_is_denied(self, ground: Client) -> None:
        assert ground.takeoff().result == DENIED
        assert ground.takeoff(5.0, nan_params=False).result == DENIED
        ess = ground.expect("EXTENDED_SYS_STATE", timeout=1.0)
        assert ess.landed_state == ON_GROUND
        assert ground.heartbeat().custom_mode == AUTO_LOITER

    def test_c16_do_set_mode_checks_only_bit0_of_param1(self, ground: Client) -> None:
        for base, (main, sub), want in (
            (1, (3, 0), POSCTL),
            (29, (4, 3), AUTO_LOITER),
            (129, (3, 0), POSCTL),
            (129, (4, 3), AUTO_LOITER),
        ):
            ack = ground.set_mode(main, sub, base=base)
            assert ack.result == ACCEPTED, f"DO_SET_MODE({base}, {main}, {sub}): {ack.result}"
            ground.wait_mode(want, timeout=1.5)
        assert ground.set_mode(3, 0, base=0).result == DENIED  # no CUSTOM_MODE_ENABLED bit
        assert ground.set_mode(4, 4).result == DENIED  # AUTO.MISSION without a mission
        assert ground.set_mode(9, 9).result == DENIED  # not a PX4 mode
        assert ground.heartbeat().custom_mode == AUTO_LOITER

    def test_c17_request_message_other_ids_unsupported(self, ground: Client) -> None:
        assert ground.command(CMD.MAV_CMD_REQUEST_MESSAGE, 253).result == UNSUPPORTED  # STATUSTEXT
        assert ground.command(CMD.MAV_CMD_REQUEST_MESSAGE, 60000).result == UNSUPPORTED

    def test_c18_set_message_interval_attitude(self, ground: Client) -> None:
        assert _ack_result(ground, CMD.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 500_000) == ACCEPTED
        ground.pump(0.1)
        att = ground.collect("ATTITUDE", 1.2)
        assert 1.0 <= rate_hz(att) <= 3.5, f"ATTITUDE at {rate_hz(att):.2f} Hz after asking for 2 Hz"
        assert _ack_result(ground, CMD.MAV_CMD_SET_MESSAGE_INTERVAL, 30, -1) == ACCEPTED
        ground.pump(0.1)
        assert ground.collect("ATTITUDE", 0.6) == [], "ATTITUDE still sent after interval -1"
        assert _ack_result(ground, CMD.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 0) == ACCEPTED
        assert rate_hz(ground.collect("ATTITUDE", 0.3)) == pytest.approx(50, rel=0.15)
        assert _ack_result(ground, CMD.MAV_CMD_SET_MESSAGE_INTERVAL, 60000, 100_000) == UNSUPPORTED

    # ------------------------------------------------------------------ §3F extras MAVProxy needs
    def test_f31_request_data_stream_is_ignored(self, ground: Client) -> None:
        def rates() -> tuple[float, float]:
            msgs = ground.collect(("ATTITUDE", "GLOBAL_POSITION_INT"), 0.6)
            return (
                rate_hz([m for m in msgs if m.get_type() == "ATTITUDE"]),
                rate_hz([m for m in msgs if m.get_type() == "GLOBAL_POSITION_INT"]),
            )

        before = rates()
        n_acks = len(ground.acks)
        ground.m.mav.request_data_stream_send(VEH_SYSID, VEH_COMPID, mavlink.MAV_DATA_STREAM_ALL, 1, 1)
        ground.m.mav.request_data_stream_send(VEH_SYSID, VEH_COMPID, mavlink.MAV_DATA_STREAM_POSITION, 2, 0)
        ground.pump(0.2)
        after = rates()
        assert after[0] == pytest.approx(before[0], rel=0.1) and after[0] == pytest.approx(50, rel=0.15)
        assert after[1] == pytest.approx(before[1], rel=0.1) and after[1] == pytest.approx(10, rel=0.15)
        assert len(ground.acks) == n_acks  # not a command: nothing answers it

    def test_f30_ftp_naks(self, ground: Client) -> None:
        def ftp(opcode: int, seq: int, data: bytes = b"") -> tuple[int, int, int, int, bytes]:
            head = struct.pack("<HBBBBBBI", seq, 0, opcode, len(data), 0, 0, 0, 0)
            ground.m.mav.file_transfer_protocol_send(
                0, VEH_SYSID, VEH_COMPID, list((head + data).ljust(251, b"\0"))
            )
            rep = ground.expect("FILE_TRANSFER_PROTOCOL", timeout=1.0, what=f"FTP reply to opcode {opcode}")
            assert (rep.target_system, rep.target_component) == (GCS_SYSID, GCS_COMPID)
            raw = bytes(rep.payload)
            rseq, _sess, op, size, req_op = struct.unpack_from("<HBBBB", raw)
            assert rseq == seq + 1
            return rseq, op, size, req_op, raw[12 : 12 + size]

        _, op, size, req_op, data = ftp(4, 10, b"@PARAM/param.pck\0")  # OpenFileRO
        assert (op, req_op, size, data[:1]) == (129, 4, 1, bytes([10]))  # NAK FileNotFound
        _, op, _, req_op, data = ftp(3, 20, b"/\0")  # ListDirectory
        assert (op, req_op, data[:1]) == (129, 3, bytes([7]))  # NAK UnknownCommand
        for opcode in (1, 2):  # TerminateSession, ResetSessions
            _, op, _, req_op, _ = ftp(opcode, 30 + opcode)
            assert (op, req_op) == (128, opcode)

    # ------------------------------------------------------------------ §3E parameters
    def test_e28_e29_param_request_list(self, ground: Client) -> None:
        ground.m.mav.param_request_list_send(VEH_SYSID, VEH_COMPID)
        values: dict[int, Any] = {}
        count = None
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and (count is None or len(values) < count):
            pv = ground.wait_for("PARAM_VALUE", timeout=1.0)
            if pv is None:
                break
            count = pv.param_count if count is None else count
            assert pv.param_count == count, "param_count changed during the list"
            values[pv.param_index] = pv
        assert count is not None and count > 20
        assert sorted(values) == list(range(count)), f"missing indices {set(range(count)) - set(values)}"
        names = [v.param_id for v in values.values()]
        assert len(set(names)) == count, "duplicate names"
        for needed in ("MIS_TAKEOFF_ALT", "RTL_RETURN_ALT", "SYS_AUTOSTART", "CTL_LAW", "COM_DL_LOSS_T"):
            assert needed in names  # E-27: MAVSDK's PX4 path needs the first two
        ints = {"CTL_LAW", "SYS_AUTOSTART", "GF_ACTION"}
        for v in values.values():  # E-29: floats REAL32, integers INT32
            assert v.param_type == (INT32 if v.param_id in ints else REAL32), v

    def test_e25_param_request_read_by_name_and_index(self, ground: Client) -> None:
        by_name = ground.read_param("MIS_TAKEOFF_ALT")
        assert by_name.param_type == REAL32 and by_name.param_value == pytest.approx(2.5)
        assert by_name.param_count > 20 and 0 <= by_name.param_index < by_name.param_count
        ground.m.mav.param_request_read_send(VEH_SYSID, VEH_COMPID, b"", by_name.param_index)
        by_index = ground.expect("PARAM_VALUE", lambda p: p.param_index == by_name.param_index, 2.0)
        assert by_index.param_id == "MIS_TAKEOFF_ALT" and same_f32(by_index.param_value, by_name.param_value)
        assert by_index.param_count == by_name.param_count
        # unknown name / index on read: PARAM_ERROR too
        ground.m.mav.param_request_read_send(VEH_SYSID, VEH_COMPID, b"NO_SUCH_PARAM", -1)
        err = ground.expect("PARAM_ERROR", timeout=1.0)
        assert err.param_id == "NO_SUCH_PARAM" and err.error == mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST

    def test_e26_param_set_echo_same_type(self, ground: Client) -> None:
        pv = ground.set_param("MPC_XY_CRUISE", 3.25)
        assert pv.param_type == REAL32 and pv.param_value == 3.25
        assert ground.read_param("MPC_XY_CRUISE").param_value == 3.25
        wire = int32_bytewise(4002)
        ground.param_set("SYS_AUTOSTART", wire, INT32)
        pv = ground.param_value("SYS_AUTOSTART")
        assert pv.param_type == INT32 and bytewise_int32(pv.param_value) == 4002
        ground.set_param("MPC_XY_CRUISE", 2.0)
        ground.param_set("SYS_AUTOSTART", int32_bytewise(4001), INT32)
        assert bytewise_int32(ground.param_value("SYS_AUTOSTART").param_value) == 4001

    def test_e27_param_set_unknown_name_gives_param_error(self, ground: Client) -> None:
        ground.param_set("NO_SUCH_PARAM", 1.0)
        err = ground.expect("PARAM_ERROR", timeout=1.0)
        assert err.param_id == "NO_SUCH_PARAM" and err.error == mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST
        assert (err.target_system, err.target_component) == (GCS_SYSID, GCS_COMPID)
        assert (err.get_srcSystem(), err.get_srcComponent()) == (VEH_SYSID, VEH_COMPID)
        assert ground.wait_for("PARAM_VALUE", lambda p: p.param_id == "NO_SUCH_PARAM", 0.3) is None

    @pytest.mark.parametrize("bad", [NAN, math.inf, -math.inf, 1000.0, 0.0])
    def test_e26_rejected_value_param_error_then_unchanged_value(self, ground: Client, bad: float) -> None:
        ground.param_set("MIS_TAKEOFF_ALT", bad)
        got = ground.collect(("PARAM_ERROR", "PARAM_VALUE"), 0.4, lambda m: m.param_id == "MIS_TAKEOFF_ALT")
        kinds = [m.get_type() for m in got]
        assert kinds[:2] == ["PARAM_ERROR", "PARAM_VALUE"], f"{bad}: got {kinds}"
        assert got[0].error == mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
        assert got[1].param_value == pytest.approx(2.5) and got[1].param_type == REAL32
        assert ground.read_param("MIS_TAKEOFF_ALT").param_value == pytest.approx(2.5)

    def test_e29_sys_autostart_int32_bytewise(self, ground: Client) -> None:
        pv = ground.read_param("SYS_AUTOSTART")
        assert pv.param_type == INT32
        assert bytewise_int32(pv.param_value) == 4001
        assert 5e-42 < pv.param_value < 6e-42  # the C-cast reading would be 4001.0

    def test_e26_param_set_with_another_integer_type_is_rejected(self, ground: Client) -> None:
        """PX4 refuses a PARAM_SET whose type is not the parameter's ("param types mismatch"); the echo must
        carry the type that was sent (E-26); NaN is rejected (docs/architecture.md). A UINT8 PARAM_SET whose
        float is NaN (bytes 00 00 c0 7f) reads as the integer 0 when decoded bytewise as UINT8."""
        try:
            ground.param_set("CTL_LAW", NAN, mavlink.MAV_PARAM_TYPE_UINT8)
            got = ground.collect(("PARAM_ERROR", "PARAM_VALUE"), 0.4, lambda m: m.param_id == "CTL_LAW")
            values = [m for m in got if m.get_type() == "PARAM_VALUE"]
            assert values, "no PARAM_VALUE after PARAM_SET CTL_LAW"
            now = bytewise_int32(values[-1].param_value)
            assert any(m.get_type() == "PARAM_ERROR" for m in got), [m.get_type() for m in got]
            assert now == 2, f"CTL_LAW changed to {now}"
        finally:
            ground.param_set("CTL_LAW", int32_bytewise(2), INT32)
            assert bytewise_int32(ground.param_value("CTL_LAW").param_value) == 2

    def test_c11_a_fresh_copy_of_a_command_is_executed_again(self, ground: Client) -> None:
        """MAVLink: confirmation 0 is a first transmission. Only retries (confirmation > 0) may be
        answered from memory; a fresh REQUEST_MESSAGE must send the message again."""
        assert _ack_result(ground, CMD.MAV_CMD_SET_MESSAGE_INTERVAL, 242, -1) == ACCEPTED
        try:
            ground.pump(0.1)
            assert ground.command(CMD.MAV_CMD_REQUEST_MESSAGE, 242).result == ACCEPTED
            ground.expect("HOME_POSITION", timeout=0.5, what="HOME_POSITION after the first request")
            ack = ground.command(CMD.MAV_CMD_REQUEST_MESSAGE, 242)  # confirmation 0 again, 2 s later (MAVSDK)
            assert ack.result == ACCEPTED
            assert ground.wait_for("HOME_POSITION", timeout=0.5) is not None, "second request not executed"
        finally:
            assert _ack_result(ground, CMD.MAV_CMD_SET_MESSAGE_INTERVAL, 242, 0) == ACCEPTED

    # ------------------------------------------------------------------ §3D mission protocol
    def test_d20_d21_d23_mission_upload_and_download(self, ground: Client) -> None:
        items = mavsdk_style_mission(HOME_LAT_E7, HOME_LON_E7, alt_m=3.0, hops=3, speed=2.0)
        assert len(items) == 6  # 3 waypoints with a speed: 6 MAVLink items (D-21)
        requests, ack = upload_mission(ground, items)
        assert ack.type == mavlink.MAV_MISSION_ACCEPTED and ack.mission_type == 0
        assert (ack.target_system, ack.target_component) == (GCS_SYSID, GCS_COMPID)
        kinds = {r.get_type() for r in requests}
        assert kinds == {"MISSION_REQUEST_INT"}, f"vehicle requested items with {kinds}"
        seqs = [r.seq for r in requests]
        assert seqs == sorted(seqs) and sorted(set(seqs)) == list(range(len(items))), seqs
        assert all((r.target_system, r.target_component) == (GCS_SYSID, GCS_COMPID) for r in requests)
        # download twice without a final MISSION_ACK (MAVProxy's `wp list`): exactly as uploaded
        for _ in range(2):
            got = download_mission(ground)
            assert len(got) == len(items)
            for want, have in zip(items, got, strict=True):
                assert same_item(want, have), f"seq {want['seq']}: uploaded {want}, downloaded {have}"
        cur = ground.expect("MISSION_CURRENT", timeout=2.0)
        assert cur.total == len(items) and cur.mission_state == mavlink.MISSION_STATE_NOT_STARTED
        # fence and rally: answered (count 0 here)
        for mtype in (1, 2):
            ground.m.mav.mission_request_list_send(VEH_SYSID, VEH_COMPID, mtype)
            cnt = ground.expect("MISSION_COUNT", lambda m, t=mtype: m.mission_type == t, 1.0)
            assert cnt.count == 0

    def test_d20_lost_item_is_requested_again(self, ground: Client) -> None:
        items = mavsdk_style_mission(HOME_LAT_E7, HOME_LON_E7, alt_m=2.0, hops=1, speed=1.0)
        ground.m.mav.mission_count_send(VEH_SYSID, VEH_COMPID, len(items), 0)
        ignored: set[int] = set()
        requests = []
        deadline = time.monotonic() + 5.0
        ack = None
        while time.monotonic() < deadline and ack is None:
            msg = ground.wait_for(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), timeout=1.0)
            if msg is None:
                break
            if msg.get_type() == "MISSION_ACK":
                ack = msg
                break
            requests.append((msg.get_type(), msg.seq))
            if msg.seq not in ignored:  # "lose" the first request of every item
                ignored.add(msg.seq)
                continue
            it = items[msg.seq]
            ground.m.mav.mission_item_int_send(
                VEH_SYSID,
                VEH_COMPID,
                it["seq"],
                it["frame"],
                it["command"],
                0,
                1,
                it["p1"],
                it["p2"],
                it["p3"],
                it["p4"],
                it["x"],
                it["y"],
                it["z"],
                0,
            )
        assert ack is not None and ack.type == mavlink.MAV_MISSION_ACCEPTED, requests
        assert [r for r in requests if r[0] != "MISSION_REQUEST_INT"] == []
        for seq in range(len(items)):
            assert requests.count(("MISSION_REQUEST_INT", seq)) >= 2, (
                f"item {seq} not re-requested: {requests}"
            )


# ====================================================================================== mission helpers
def _enu_to_e7(lat_e7: int, lon_e7: int, east_m: float, north_m: float) -> tuple[int, int]:
    lat = lat_e7 * 1e-7
    return (
        round((lat + north_m / 111_132.0) * 1e7),
        round((lon_e7 * 1e-7 + east_m / (111_320.0 * math.cos(math.radians(lat)))) * 1e7),
    )


def mavsdk_style_mission(
    lat_e7: int,
    lon_e7: int,
    *,
    alt_m: float,
    hops: int,
    speed: float,
    step_m: float = 2.0,
    radius_m: float = 3.0,
) -> list[dict[str, Any]]:
    """What MAVSDK uploads (§3D-21): NAV_WAYPOINT frame 6 + DO_CHANGE_SPEED frame 2 per waypoint."""
    out: list[dict[str, Any]] = []
    offsets = [(0.0, 0.0), (0.0, step_m), (step_m, step_m), (step_m, 0.0)][:hops]
    for e, n in offsets:
        x, y = _enu_to_e7(lat_e7, lon_e7, e, n)
        out.append(
            dict(
                frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                command=mavlink.MAV_CMD_NAV_WAYPOINT,
                p1=0.0,
                p2=radius_m,
                p3=0.0,
                p4=NAN,
                x=x,
                y=y,
                z=alt_m,
            )
        )
        out.append(
            dict(
                frame=mavlink.MAV_FRAME_MISSION,
                command=mavlink.MAV_CMD_DO_CHANGE_SPEED,
                p1=1.0,
                p2=speed,
                p3=-1.0,
                p4=0.0,
                x=0,
                y=0,
                z=NAN,
            )
        )
    for i, it in enumerate(out):
        it["seq"] = i
    return out


def upload_mission(c: Client, items: list[dict[str, Any]], timeout: float = 10.0) -> tuple[list[Any], Any]:
    """MISSION_COUNT, answer every request the vehicle makes, return (requests, final MISSION_ACK)."""
    c.m.mav.mission_count_send(VEH_SYSID, VEH_COMPID, len(items), 0)
    requests: list[Any] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = c.wait_for(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), timeout=1.0)
        if msg is None:
            break
        if msg.get_type() == "MISSION_ACK":
            return requests, msg
        requests.append(msg)
        it = items[msg.seq]
        c.m.mav.mission_item_int_send(
            VEH_SYSID,
            VEH_COMPID,
            it["seq"],
            it["frame"],
            it["command"],
            1 if it["seq"] == 0 else 0,
            1,
            it["p1"],
            it["p2"],
            it["p3"],
            it["p4"],
            it["x"],
            it["y"],
            it["z"],
            0,
        )
    raise AssertionError(f"no MISSION_ACK; requests so far: {[(r.get_type(), r.seq) for r in requests]}")


def download_mission(c: Client) -> list[Any]:
    c.m.mav.mission_request_list_send(VEH_SYSID, VEH_COMPID, 0)
    cnt = c.expect("MISSION_COUNT", lambda m: m.mission_type == 0, 2.0)
    assert (cnt.target_system, cnt.target_component) == (GCS_SYSID, GCS_COMPID)
    out = []
    for seq in range(cnt.count):
        item = None
        for _ in range(3):
            c.m.mav.mission_request_int_send(VEH_SYSID, VEH_COMPID, seq, 0)
            item = c.wait_for("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s, 0.7)
            if item is not None:
                break
        assert item is not None, f"no MISSION_ITEM_INT {seq}"
        out.append(item)
    return out


def same_item(want: dict[str, Any], have: Any) -> bool:
    floats = [
        (want[k], getattr(have, a))
        for k, a in (("p1", "param1"), ("p2", "param2"), ("p3", "param3"), ("p4", "param4"), ("z", "z"))
    ]
    return (
        have.seq == want["seq"]
        and have.frame == want["frame"]
        and have.command == want["command"]
        and (have.x, have.y) == (want["x"], want["y"])
        and all(same_f32(a, b) for a, b in floats)
    )


# ====================================================================================== in flight
class TestInFlight:
    """File order matters: each test leaves the vehicle as the next one expects."""

    def test_c12_c14_b8_mavsdk_takeoff_nan_climbs_to_mis_takeoff_alt(self, flight: Client) -> None:
        states: list[int] = []
        modes: list[int] = []

        def hook(m: Any) -> None:
            if m.get_type() == "EXTENDED_SYS_STATE" and (not states or states[-1] != m.landed_state):
                states.append(m.landed_state)
            elif m.get_type() == "HEARTBEAT" and (not modes or modes[-1] != m.custom_mode):
                modes.append(m.custom_mode)

        flight.hooks.append(hook)
        try:
            flight.wait_landed(ON_GROUND, 2.0)
            flight.arm()
            ack = flight.takeoff()  # MAVSDK, PX4 identity: every param NaN
            assert ack.result == ACCEPTED
            flight.wait_landed(IN_AIR, 20.0)
            flight.wait_mode(AUTO_LOITER, 10.0)
            flight.wait_sim(1.0)
        finally:
            flight.hooks.remove(hook)
        assert states == [ON_GROUND, TAKEOFF, IN_AIR], f"landed_state sequence {states}"
        assert AUTO_TAKEOFF in modes and modes[-1] == AUTO_LOITER, [hex(m) for m in modes]
        _, _, z = flight.position()
        assert -z == pytest.approx(2.5, abs=0.1), "MIS_TAKEOFF_ALT is 2.5 m"
        assert flight.last["GLOBAL_POSITION_INT"].relative_alt == pytest.approx(2500, abs=100)

    def test_ctl_debug_float_array_in_hover(self, flight: Client) -> None:
        arr = flight.collect("DEBUG_FLOAT_ARRAY", 1.0)
        assert arr and all(a.name == "CTL" and a.array_id == 1 for a in arr)
        assert rate_hz(arr) == pytest.approx(50, rel=0.15)
        u1 = [a.data[0] for a in arr]
        mean_u1 = sum(u1) / len(u1)
        assert mean_u1 == pytest.approx(HOVER_U1_N, abs=0.03), f"mean U1 in hover {mean_u1:.3f} N"
        assert all(a.data[CTL_LAW_INDEX] == 2.0 for a in arr)  # ASTRL

    def test_named_value_float_and_attitude_target(self, flight: Client) -> None:
        msgs = flight.collect(("NAMED_VALUE_FLOAT", "ATTITUDE_TARGET"), 1.0)
        nvf = [m for m in msgs if m.get_type() == "NAMED_VALUE_FLOAT"]
        assert {m.name for m in nvf} == {"U1", "U2", "U3", "U4"}
        u1 = [m.value for m in nvf if m.name == "U1"]
        assert rate_hz([m for m in nvf if m.name == "U1"]) == pytest.approx(5, rel=0.2)
        assert sum(u1) / len(u1) == pytest.approx(HOVER_U1_N, abs=0.04)
        at = [m for m in msgs if m.get_type() == "ATTITUDE_TARGET"]
        assert rate_hz(at) == pytest.approx(50, rel=0.15)
        last = at[-1]
        assert sum(q * q for q in last.q) == pytest.approx(1.0, abs=1e-3)
        assert 0.0 < last.thrust < 1.0

    def _u1_and_pos(self, c: Client, duration: float) -> tuple[float, list[tuple[float, float, float]]]:
        msgs = c.collect(("DEBUG_FLOAT_ARRAY", "LOCAL_POSITION_NED"), duration)
        u1 = [m.data[0] for m in msgs if m.get_type() == "DEBUG_FLOAT_ARRAY"]
        pos = [(m.x, m.y, m.z) for m in msgs if m.get_type() == "LOCAL_POSITION_NED"]
        assert u1 and pos
        return sum(u1) / len(u1), pos

    def _switch_law(self, c: Client, law: int) -> None:
        c.param_set("CTL_LAW", int32_bytewise(law), INT32)
        pv = c.param_value("CTL_LAW")
        assert pv.param_type == INT32 and bytewise_int32(pv.param_value) == law
        c.expect("DEBUG_FLOAT_ARRAY", lambda a: a.data[CTL_LAW_INDEX] == float(law), 1.0, f"CTL law {law}")

    def _bumpless_switches(self, c: Client, laws: tuple[int, ...]) -> list[str]:
        """Switch through ``laws``; returns what went wrong (U1 jump >= 0.05 N, hover left by >= 0.2 m)."""
        p0 = c.position(0.2)
        problems = []
        prev = int(c.expect("DEBUG_FLOAT_ARRAY").data[CTL_LAW_INDEX])
        for law in laws:
            u_before, _ = self._u1_and_pos(c, 0.12)  # ~0.6 s of vehicle time at 5x: 30 samples
            self._switch_law(c, law)
            u_after, pos = self._u1_and_pos(c, 0.12)
            _, more = self._u1_and_pos(c, 0.4)  # 2 s more of vehicle time
            dev = max(math.dist(p0, p) for p in pos + more)
            if abs(u_after - u_before) >= 0.05 or dev >= 0.2:
                problems.append(
                    f"CTL_LAW {prev}->{law}: mean U1 {u_before:.3f} -> {u_after:.3f} N, "
                    f"hover left by up to {dev:.2f} m"
                )
            prev = law
        return problems

    def test_ctl_law_switch_in_flight_without_thrust_jump(self, flight: Client) -> None:
        problems = self._bumpless_switches(flight, (1, 3, 2))  # TSTA, PID, back to ASTRL
        assert all(f"Control law {n}" in flight.statustexts for n in ("TSTA", "PID", "ASTRL"))
        assert not problems, "; ".join(problems)
        flight.wait_sim(1.0)

    def test_c15_b8_land_landing_then_on_ground(self, flight: Client) -> None:
        states: list[int] = []
        flight.hooks.append(
            lambda m: (
                states.append(m.landed_state)
                if m.get_type() == "EXTENDED_SYS_STATE" and (not states or states[-1] != m.landed_state)
                else None
            )
        )
        try:
            ack = flight.command(CMD.MAV_CMD_NAV_LAND, *([NAN] * 7))  # MAVSDK: land where you are
            assert ack.result == ACCEPTED
            flight.wait_mode(AUTO_LAND, 2.0)
            flight.wait_landed(ON_GROUND, 30.0)
        finally:
            flight.hooks.pop()
        assert states[0] in (IN_AIR, LANDING) and states[-2:] == [LANDING, ON_GROUND], states
        _, _, z = flight.position(0.2)
        assert abs(z) < 0.1
        hb = flight.wait_armed(False, timeout=3.0)  # COM_DISARM_LAND 2 s (optional auto-disarm, C-15)
        assert hb.system_status == mavlink.MAV_STATE_STANDBY

    def test_c14_mavproxy_takeoff_5_is_relative(self, flight: Client) -> None:
        flight.arm()
        ack = flight.takeoff(5.0, nan_params=False)  # MAVProxy `takeoff 5`: params 0, param7 = 5
        assert ack.result == ACCEPTED
        flight.wait_landed(IN_AIR, 30.0)
        flight.wait_mode(AUTO_LOITER, 10.0)
        flight.wait_sim(1.0)
        assert -flight.position(0.3)[2] == pytest.approx(5.0, abs=0.15)
        flight.land_and_disarm()

    def test_c14_param7_above_home_altitude_is_amsl(self, flight: Client) -> None:
        flight.arm()
        ack = flight.takeoff(HOME_ALT_M + 3.0)  # 63 m AMSL with home at 60 m: 3 m above home
        assert ack.result == ACCEPTED
        flight.wait_landed(IN_AIR, 30.0)
        flight.wait_mode(AUTO_LOITER, 10.0)
        flight.wait_sim(1.0)
        assert -flight.position(0.3)[2] == pytest.approx(3.0, abs=0.15)
        assert flight.last["GLOBAL_POSITION_INT"].alt == pytest.approx(63000, abs=150)

    def test_d24_mission_run_reports_progress_and_ends_in_hold(self, flight: Client) -> None:
        gpi = flight.expect("GLOBAL_POSITION_INT")
        items = mavsdk_style_mission(gpi.lat, gpi.lon, alt_m=3.0, hops=3, speed=2.0, radius_m=0.5)
        _, ack = upload_mission(flight, items)
        assert ack.type == mavlink.MAV_MISSION_ACCEPTED
        reached: list[int] = []
        states: list[int] = []

        def hook(m: Any) -> None:
            if m.get_type() == "MISSION_ITEM_REACHED":
                reached.append(m.seq)
            elif m.get_type() == "MISSION_CURRENT" and (not states or states[-1] != m.mission_state):
                states.append(m.mission_state)

        flight.hooks.append(hook)
        try:
            assert flight.command(CMD.MAV_CMD_MISSION_START, 0, 0).result == ACCEPTED
            flight.wait_mode(AUTO_MISSION, 2.0)
            flight.expect(
                "MISSION_CURRENT",
                lambda m: m.mission_state == mavlink.MISSION_STATE_COMPLETE,
                30.0,
                "MISSION_CURRENT COMPLETE",
            )
            flight.wait_mode(AUTO_LOITER, 3.0)
            flight.pump(0.3)
        finally:
            flight.hooks.remove(hook)
        assert sorted(set(reached)) == list(range(len(items))), f"ITEM_REACHED for {reached}"
        assert reached == sorted(reached)
        assert mavlink.MISSION_STATE_ACTIVE in states and states[-1] == mavlink.MISSION_STATE_COMPLETE, states
        last = flight.expect("MISSION_CURRENT", timeout=2.0)
        assert last.total == len(items) and last.mission_state == mavlink.MISSION_STATE_COMPLETE
        _, _, z = flight.position(0.3)
        end = flight.expect("GLOBAL_POSITION_INT")  # holding at the last waypoint (2 m east, 2 m north)
        assert abs(end.lat - items[4]["x"]) < 30 and abs(end.lon - items[4]["y"]) < 30  # within ~0.3 m
        assert -z == pytest.approx(3.0, abs=0.3)
        assert flight.heartbeat().custom_mode == AUTO_LOITER

    def test_gust_wind_cov_in_flight(self, flight: Client) -> None:
        ack = flight.command(CMD.MAV_CMD_USER_1, 3, 5, 225, 0, 0)  # paper's gust: from 225 deg (toward +E +N)
        assert ack.result == ACCEPTED
        flight.pump(0.1)
        wc = flight.collect("WIND_COV", 0.6)
        assert len(wc) >= 5
        for w in wc:
            speed = math.hypot(w.wind_x, w.wind_y)
            assert 3.0 - 1e-3 <= speed <= 5.0 + 1e-3, f"gust speed {speed}"
            assert w.wind_x > 0 and w.wind_y > 0 and w.wind_x == pytest.approx(w.wind_y, rel=1e-3), w
            assert abs(w.wind_z) < 1e-6
        assert len({round(math.hypot(w.wind_x, w.wind_y), 4) for w in wc}) > 1, "gust never resampled"
        assert flight.command(CMD.MAV_CMD_USER_1, 0, 0, 0, 0, 0).result == ACCEPTED
        flight.pump(0.1)
        wc = flight.collect("WIND_COV", 0.3)
        assert wc and all(math.hypot(w.wind_x, w.wind_y) < 1e-6 for w in wc)
        for bad in (
            (5, 3, 225, 0, 0),
            (NAN, 5, 225, 0, 0),
            (-1, 5, 225, 0, 0),
            (3, 5, NAN, 0, 0),
            (3, 5, math.inf, 0, 0),
            (3, 5, 225, -1, 0),
        ):
            assert flight.command(CMD.MAV_CMD_USER_1, *bad).result == DENIED, f"gust {bad} not denied"
        wc = flight.collect("WIND_COV", 0.3)
        assert wc and all(math.hypot(w.wind_x, w.wind_y) < 1e-6 for w in wc), "a denied gust changed the wind"
        flight.wait_sim(2.0)  # let the hover settle after the gust

    def test_c_command_int_do_reposition(self, flight: Client) -> None:
        """§3C: COMMAND_INT is handled like COMMAND_LONG. DO_REPOSITION as COMMAND_INT (what MAVSDK's
        goto_location sends) carries lat/lon as degE7 integers in x/y and z in the message's frame."""
        p0 = flight.position(0.3)
        gpi = flight.expect("GLOBAL_POSITION_INT")
        lat_e7, lon_e7 = _enu_to_e7(gpi.lat, gpi.lon, 0.0, 2.0)  # 2 m north
        flight.m.mav.command_int_send(
            VEH_SYSID,
            VEH_COMPID,
            mavlink.MAV_FRAME_GLOBAL_INT,
            CMD.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            1,
            0,
            NAN,
            lat_e7,
            lon_e7,
            gpi.alt / 1000.0,
        )
        ack = flight.expect("COMMAND_ACK", lambda a: a.command == CMD.MAV_CMD_DO_REPOSITION, 2.0)
        assert ack.result == ACCEPTED
        flight.wait_sim(3.0)
        p1 = flight.position(0.2)
        want = (p0[0] + 2.0, p0[1], p0[2])
        off = math.dist(p1, want)
        assert off < 0.3, f"at {tuple(round(v, 2) for v in p1)} NED, {off:.2f} m from {want}"
        flight.m.mav.command_int_send(VEH_SYSID, VEH_COMPID, mavlink.MAV_FRAME_GLOBAL_INT,
                                      CMD.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, NAN, gpi.lat, gpi.lon,
                                      gpi.alt / 1000.0)
        flight.expect("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), p0) < 0.2, 20.0,
                      "vehicle back at its hover point")
        flight.wait_sim(1.0)

    def test_ctl_law_switch_from_csmc(self, flight: Client) -> None:
        """docs/architecture.md: the law is switchable while flying. Leaving CSMC must not upset the hover
        either."""
        p0 = flight.position(0.3)
        self._switch_law(flight, 0)  # CSMC
        flight.wait_sim(1.0)
        _, pos = self._u1_and_pos(flight, 0.2)
        assert max(math.dist(p0, p) for p in pos) < 0.2, "CSMC itself does not hold the hover"
        problems = self._bumpless_switches(flight, (2,))  # CSMC -> ASTRL
        assert not problems, "; ".join(problems)
