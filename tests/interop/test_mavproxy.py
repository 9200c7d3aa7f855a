"""MAVProxy 1.8.75 against the real ``sim-vehicle`` (docs/clients.md §2, §3 D/E/F, §4).

The vehicle sends to ``udpout://127.0.0.1:<port>``; MAVProxy listens there (``udpin``) and is driven through
a pipe in its normal interactive mode (``tests/interop/mavproxy_driver.py``). Every step waits on a
bounded regex match of MAVProxy's console output, never on a sleep.

``test_mavproxy_full_flight``: heartbeat and PX4 mode, parameter download, show/set of a float and a
bytewise int parameter, arm, ``takeoff 3``, ``wp load`` / ``wp list`` of a QGC WPL 110 file, mission run
with ``long DO_SET_MODE 1 4 4``, ``long NAV_LAND``, auto-disarm, quit by closing stdin, then the telemetry
log read back with ``mavlogdump.py``.

``test_mavproxy_mission_with_heading``: the same kind of mission, but with the waypoints' yaw (param4) at
0 deg (north), which is what a zero-filled QGC WPL line means, while the vehicle points east.

MAVProxy quirks the tests are built around (all in 1.8.75):

* ``mode NAME`` fails for PX4 identity, so modes are set with ``long DO_SET_MODE 1 <main> <sub>``.
* ``land`` sends DO_LAND_START, so landing uses ``long NAV_LAND 0 0 0 nan nan nan nan``.
* ``wp load`` uploads line 0 of the file as seq 0 and a PX4-style vehicle flies it, so line 0 is written
  at the current position, frame 3, at the waypoint altitude.
* There is no "Reached waypoint" line: MAVProxy prints ``waypoint N`` when MISSION_CURRENT.seq changes,
  and the vehicle's STATUSTEXT as ``AP: <text>``; MISSION_ITEM_REACHED is checked in the tlog.
* "Mode X" is announced at most once per 2 s (``mavproxy_link``: ``last_mode_announce + 2``), so a short
  mode, or a return to the last announced mode within 2 s, is never printed. Mode changes are therefore
  checked in the vehicle's HEARTBEAT (``status HEARTBEAT``) and its "AP: Mode ..." STATUSTEXT.
* ``param set`` prints nothing on success (only "Failed to set ..." after its retries); its cached value
  changes only when the vehicle's PARAM_VALUE echo arrives, so ``param show`` after it checks the echo.
* After arming it prints "Arming checks disabled" because a PX4 vehicle has neither ARMING_CHECK nor
  ARMING_SKIPCHK (harmless).
* Closing stdin shuts it down cleanly ("Unloading module ...") but the exit status is always 1.
"""

from __future__ import annotations

import math
import re
import time
from pathlib import Path
from typing import Any

import pytest

from tests.interop.mavproxy_driver import MavProxy, mavlogdump

WP_ALT_M = 3.0
SPACING_M = 2.0
EARTH_R_M = 6_371_000.0
PROMPT = r"(?:[A-Z_]+> )*"  # MAVProxy's prompt (e.g. "LOITER> ") glued in front of printed lines
GPI = re.compile(r"GLOBAL_POSITION_INT \{time_boot_ms : \d+, lat : (-?\d+), lon : (-?\d+), alt : -?\d+, "
                 r"relative_alt : (-?\d+), vx : -?\d+, vy : -?\d+, vz : -?\d+, hdg : (\d+)\}")
WP_LINE = re.compile(r"^" + PROMPT + r"(\d+) (\d+) (-?\d+\.\d+) (-?\d+\.\d+) (-?\d+\.\d+) "
                     r"p1=(\S+) p2=(\S+) p3=(\S+) p4=(\S+) cur=(\d) auto=(\d)$")
HEARTBEAT = re.compile(r"HEARTBEAT \{type : 2, autopilot : 12, base_mode : (\d+), custom_mode : (\d+),")
MISSION_CURRENT = re.compile(r"MISSION_CURRENT \{seq : (\d+), total : (\d+), mission_state : (\d+)")
ARMED = r"^" + PROMPT + r"ARMED$"
DISARMED = r"^" + PROMPT + r"DISARMED$"
LOITER, MISSION = (4, 3), (4, 4)  # PX4 (main, sub) modes: AUTO.LOITER (hold), AUTO.MISSION


# ---------------------------------------------------------------------------------------------- helpers
def position(mp: MavProxy) -> tuple[float, float, float, float]:
    """(lat deg, lon deg, relative alt m, heading deg) from ``status GLOBAL_POSITION_INT``."""
    m = mp.command("status GLOBAL_POSITION_INT", GPI, 3, advance=False)
    return int(m[1]) / 1e7, int(m[2]) / 1e7, int(m[3]) / 1000.0, int(m[4]) / 100.0


def heading_error_deg(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def wait_mode(mp: MavProxy, mode: tuple[int, int], what: str, timeout: float = 5.0) -> None:
    """Poll ``status HEARTBEAT`` until the vehicle's custom_mode is the PX4 (main, sub) mode."""
    custom = mode[0] << 16 | mode[1] << 24
    mp.poll("status HEARTBEAT", HEARTBEAT, lambda m: int(m[2]) == custom, timeout, what)


def offset_m(lat0: float, lon0: float, lat: float, lon: float) -> tuple[float, float]:
    """(north, east) metres of (lat, lon) from (lat0, lon0), flat earth (fine over a few metres)."""
    north = math.radians(lat - lat0) * EARTH_R_M
    return north, math.radians(lon - lon0) * EARTH_R_M * math.cos(math.radians(lat0))


def square(lat0: float, lon0: float) -> list[tuple[float, float]]:
    """Line 0 at the current position, then 3 waypoints 2 m apart: north, north-east, east."""
    dlat = math.degrees(SPACING_M / EARTH_R_M)
    dlon = dlat / math.cos(math.radians(lat0))
    return [(lat0, lon0), (lat0 + dlat, lon0), (lat0 + dlat, lon0 + dlon), (lat0, lon0 + dlon)]


def write_wpl(path: Path, points: list[tuple[float, float]], yaw: str) -> list[tuple[float, float]]:
    """A QGC WPL 110 file of NAV_WAYPOINTs (16) in frame 3 (GLOBAL_RELATIVE_ALT) at WP_ALT_M, param4 = yaw.

    Returns the positions as written (7 decimals)."""
    rows = ["QGC WPL 110"]
    for i, (lat, lon) in enumerate(points):
        rows.append(f"{i}\t{int(i == 0)}\t3\t16\t0\t0\t0\t{yaw}\t{lat:.7f}\t{lon:.7f}\t{WP_ALT_M}\t1")
    path.write_text("\n".join(rows) + "\n")
    return [(round(lat, 7), round(lon, 7)) for lat, lon in points]


def connect(mp: MavProxy) -> int:
    """Heartbeat, PX4 mode and the parameter download; returns the parameter count MAVProxy reports."""
    mp.expect(r"Detected vehicle 1:1 on link 0", 15, "heartbeat from sysid 1 compid 1")
    t_connected = time.monotonic()
    mp.expect(r"online system 1", 5, "system 1 online")
    # PX4 custom mode AUTO.LOITER (main 4, sub 3) is shown as LOITER, in the prompt and a "Mode" line
    mp.expect(r"^" + PROMPT + r"Mode LOITER$", 5, "PX4 mode shown")
    m = mp.expect(r"Received (\d+) parameters$", 5, "parameter download (within 5 s of connection)")
    took = time.monotonic() - t_connected
    assert took <= 5.0, f"parameters took {took:.1f} s after the heartbeat"
    n = int(m[1])
    assert n > 50, n
    return n


def arm_and_take_off(mp: MavProxy) -> tuple[float, float, float]:
    """``arm throttle`` then ``takeoff 3``; returns (lat, lon, heading) where the vehicle hovers at 3 m."""
    mp.command("arm throttle", r"Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", 5, "arm ACK")
    mp.expect(ARMED, 5, "armed shown")
    mp.command("takeoff 3", r"Got COMMAND_ACK: NAV_TAKEOFF: ACCEPTED", 5, "takeoff ACK")
    mp.expect(r"AP: Takeoff to 3\.0 m", 5, "vehicle's takeoff STATUSTEXT")
    mp.expect(r"AP: Takeoff complete", 20, "takeoff complete")
    wait_mode(mp, LOITER, "back to AUTO.LOITER (hold) after takeoff")
    lat, lon, alt, hdg = position(mp)
    assert abs(alt - 3.0) < 0.3, f"relative altitude after takeoff 3: {alt:.2f} m"
    return lat, lon, hdg


def load_and_list(mp: MavProxy, wpl: Path, written: list[tuple[float, float]], p4: str) -> None:
    """``wp load`` the file, then ``wp list`` and compare every item with the file."""
    mp.command(f"wp load {wpl}", r"Loaded 4 waypoints from ", 5, "wp load read the file")
    mp.expect(r"Sent all 4 waypoints", 10, "upload (vehicle requested every item)")
    mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 5, "upload accepted")
    mp.command("wp list", r"Requesting 4 waypoints", 5, "download count")
    for seq, (lat, lon) in enumerate(written):
        m = mp.expect(WP_LINE, 5, f"wp list item {seq}")
        assert (int(m[1]), int(m[2])) == (16, 3), m[0]
        assert abs(float(m[3]) - lat) < 2e-7 and abs(float(m[4]) - lon) < 2e-7, (m[0], lat, lon)
        assert abs(float(m[5]) - WP_ALT_M) < 1e-3, m[0]
        assert m[9] == p4, m[0]
        assert (int(m[10]), int(m[11])) == (int(seq == 0), 1), m[0]
    mp.expect(r"Saved 4 waypoints to ", 5, "wp list complete")


def start_mission(mp: MavProxy) -> None:
    mp.command("long DO_SET_MODE 1 4 4", r"Got COMMAND_ACK: DO_SET_MODE: ACCEPTED", 3, "AUTO.MISSION ACK")
    mp.expect(r"AP: Mode AUTO\.MISSION", 3, "vehicle in AUTO.MISSION")


def mission_altitudes(tlog: Path) -> tuple[list[float], bool]:
    """Relative altitudes (m) in the tlog from the mission's start to its end (or the end of the log), and
    whether the end was seen. Start: STATUSTEXT "Mode AUTO.MISSION" or MISSION_CURRENT mission_state ACTIVE;
    end: "Mission finished" or mission_state COMPLETE. MISSION_CURRENT repeats at 1 Hz, so one datagram lost
    by a busy MAVProxy cannot hide either."""
    alts: list[float] = []
    inside = False
    for line in mavlogdump(tlog, "GLOBAL_POSITION_INT,STATUSTEXT,MISSION_CURRENT").splitlines():
        if "srcSystem=1 " not in line:
            continue
        if "STATUSTEXT" in line or "MISSION_CURRENT" in line:
            if "text : Mode AUTO.MISSION," in line or "mission_state : 3," in line:
                inside = True
            elif ("text : Mission finished," in line or "mission_state : 5," in line) and inside:
                return alts, True
        elif inside:
            alts.append(int(re.search(r"relative_alt : (-?\d+)", line)[1]) / 1000.0)
    return alts, False


def check_tlog(tlog: Path, n_params: int) -> None:
    """What the vehicle sent, decoded from MAVProxy's telemetry log by ``mavlogdump.py``."""
    vehicle = "srcSystem=1 srcComponent=1"
    hb = [ln for ln in mavlogdump(tlog, "HEARTBEAT").splitlines() if vehicle in ln]
    assert len(hb) >= 10, f"{len(hb)} vehicle HEARTBEATs in the tlog"
    assert all("type : 2, autopilot : 12," in ln for ln in hb), hb[0]  # quadrotor, PX4
    base_modes = {int(re.search(r"base_mode : (\d+)", ln)[1]) for ln in hb}
    assert all(b & 1 for b in base_modes), base_modes  # CUSTOM_MODE_ENABLED
    assert any(b & 128 for b in base_modes), base_modes  # SAFETY_ARMED while flying
    assert any(not b & 128 for b in base_modes), base_modes  # and not before arming / after the auto-disarm

    acks = [ln for ln in mavlogdump(tlog, "COMMAND_ACK").splitlines() if vehicle in ln]
    for cmd in (400, 22, 176, 21):  # ARM_DISARM, NAV_TAKEOFF, DO_SET_MODE, NAV_LAND: ACCEPTED
        assert any(f"command : {cmd}, result : 0," in ln for ln in acks), f"no ACCEPTED ack for {cmd}: {acks}"

    pv = [ln for ln in mavlogdump(tlog, "PARAM_VALUE").splitlines() if vehicle in ln]
    counts = {int(re.search(r"param_count : (\d+)", ln)[1]) for ln in pv}
    indices = {int(re.search(r"param_index : (\d+)", ln)[1]) for ln in pv}
    assert counts == {n_params}, f"param_count {counts}, MAVProxy said {n_params}"
    assert set(range(n_params)) <= indices, sorted(set(range(n_params)) - indices)
    echo = "param_id : MIS_TAKEOFF_ALT, param_value : 3.0,"
    assert any(echo in ln for ln in pv), "no PARAM_VALUE echo of MIS_TAKEOFF_ALT 3"

    reached = re.findall(r"MISSION_ITEM_REACHED \{seq : (\d+)", mavlogdump(tlog, "MISSION_ITEM_REACHED"))
    assert {int(s) for s in reached} == {0, 1, 2, 3}, reached
    alts, finished = mission_altitudes(tlog)
    assert finished and alts, (finished, len(alts))
    assert max(abs(a - WP_ALT_M) for a in alts) < 0.5, f"altitude in the mission: {min(alts)}..{max(alts)} m"


# ---------------------------------------------------------------------------------------------- tests
@pytest.mark.timeout(100)
def test_mavproxy_full_flight(vehicle_process: Any, tmp_path: Path) -> None:
    vp = vehicle_process()
    mp = MavProxy(vp.port, tmp_path / "mavproxy")
    try:
        n_params = connect(mp)
        wait_mode(mp, LOITER, "HEARTBEAT custom_mode AUTO.LOITER on the ground")

        # parameters: a float, set and echoed; a bytewise-encoded INT32
        mp.command("param show MIS_TAKEOFF_ALT", r"MIS_TAKEOFF_ALT\s+2\.5$", 3, "MIS_TAKEOFF_ALT default")
        mp.send("param set MIS_TAKEOFF_ALT 3")  # silent on success
        mp.poll("param show MIS_TAKEOFF_ALT", r"MIS_TAKEOFF_ALT\s+(\S+)$", lambda m: float(m[1]) == 3.0, 5,
                "MIS_TAKEOFF_ALT shows 3 after `param set MIS_TAKEOFF_ALT 3`")
        mp.command("param show SYS_AUTOSTART", r"SYS_AUTOSTART\s+4001$", 3, "SYS_AUTOSTART decoded bytewise")

        lat0, lon0, hdg0 = arm_and_take_off(mp)

        # mission: line 0 here, then 2 m north, north-east, east; yaw NaN = keep the heading (PX4 meaning)
        wpl = tmp_path / "square.waypoints"
        load_and_list(mp, wpl, write_wpl(wpl, square(lat0, lon0), "nan"), "nan")
        start_mission(mp)
        wait_mode(mp, MISSION, "HEARTBEAT custom_mode AUTO.MISSION")
        for seq in (1, 2, 3):  # MISSION_CURRENT progress; seq 0 is where the vehicle already is
            mp.expect(rf"^{PROMPT}waypoint {seq}$", 10, f"mission progress to item {seq}")
        mp.expect(r"AP: Mission finished", 15, "mission finished")
        mp.expect(r"AP: Mode AUTO\.LOITER", 5, "AUTO.LOITER after the mission")
        wait_mode(mp, LOITER, "AUTO.LOITER in the HEARTBEAT after the mission")
        m = mp.command("status MISSION_CURRENT", MISSION_CURRENT, 3, "MISSION_CURRENT")
        assert (int(m[1]), int(m[2]), int(m[3])) == (3, 4, 5), m[0]  # last item, 4 items, COMPLETE
        lat, lon, alt, hdg = position(mp)
        north, east = offset_m(lat0, lon0, lat, lon)
        assert math.hypot(north, east - SPACING_M) < 0.5, f"ended at N {north:.2f} E {east:.2f} m, not item 3"
        assert abs(alt - WP_ALT_M) < 0.3, alt
        assert heading_error_deg(hdg, hdg0) < 10.0, (hdg0, hdg)  # yaw NaN: heading kept

        # land where it is; the vehicle auto-disarms 2 s (COM_DISARM_LAND) after touchdown
        mp.command("long NAV_LAND 0 0 0 nan nan nan nan", r"Got COMMAND_ACK: NAV_LAND: ACCEPTED", 3,
                   "land ACK")
        mp.expect(r"AP: Mode AUTO\.LAND", 5, "vehicle in AUTO.LAND")
        mp.expect(r"AP: Landed", 20, "touchdown")
        after_touchdown = mp.cursor
        mp.expect(DISARMED, 10, "auto-disarm after landing")
        # the vehicle's STATUSTEXT may be printed before or after MAVProxy's DISARMED
        mp.expect(r"AP: Auto-disarm after landing", 3, "auto-disarm STATUSTEXT", start=after_touchdown)
        _, _, alt, _ = position(mp)
        assert abs(alt) < 0.2, f"relative altitude after landing: {alt:.2f} m"
        mp.command("status EXTENDED_SYS_STATE", r"EXTENDED_SYS_STATE \{vtol_state : \d+, landed_state : 1\}",
                   3, "landed_state ON_GROUND")

        # quit: closing stdin is MAVProxy's way out; it unloads its modules (and exits with 1 regardless)
        mp.close()
        assert mp.exited_by_itself, f"MAVProxy did not exit after stdin closed\n{mp.tail()}"
        assert mp.seen(r"Unloading module link"), mp.tail()
        assert not mp.seen(r"Failed to set|ERROR in command|Unknown command"), mp.tail(200)
    finally:
        mp.close()
        vp.stop()

    check_tlog(mp.tlog, n_params)


@pytest.mark.timeout(60)
def test_mavproxy_mission_with_heading(vehicle_process: Any, tmp_path: Path) -> None:
    """A mission whose waypoints ask for heading 0 (north) while the vehicle points east (90 deg).

    Expected (as PX4 does): turn to north and fly the three waypoints at 3 m, "Mission finished", hold
    there facing north. (This once crashed the vehicle: the heading went to the controller as a step.)
    """
    vp = vehicle_process()
    mp = MavProxy(vp.port, tmp_path / "mavproxy")
    try:
        connect(mp)
        lat0, lon0, hdg0 = arm_and_take_off(mp)
        assert heading_error_deg(hdg0, 90.0) < 10.0, f"precondition: the vehicle points east, not {hdg0}"
        wpl = tmp_path / "north.waypoints"
        load_and_list(mp, wpl, write_wpl(wpl, square(lat0, lon0), "0"), "0.0")
        start_mission(mp)
        try:
            mp.expect(r"AP: Mission finished", 10, "mission finished")
            finished_console = True
        except AssertionError:
            finished_console = False
        lat, lon, alt, hdg = position(mp)
        north, east = offset_m(lat0, lon0, lat, lon)
    finally:
        mp.close()
        vp.stop()

    alts, _ = mission_altitudes(mp.tlog)
    low, high = (min(alts), max(alts)) if alts else (math.nan, math.nan)
    # MAVProxy's tlog may end a few hundred ms before its console (its last writes are not always flushed
    # when it quits right after "Mission finished"), so the finish is taken from the console and the tlog
    # supplies the altitude profile of the mission, which must be there.
    assert finished_console, "MAVProxy did not print the vehicle's 'Mission finished'"
    assert len(alts) >= 10, f"only {len(alts)} GLOBAL_POSITION_INT samples of the mission in the tlog"
    assert abs(low - WP_ALT_M) < 0.5 and abs(high - WP_ALT_M) < 0.5, (low, high)
    assert math.hypot(north, east - SPACING_M) < 0.5, (north, east)
    assert heading_error_deg(hdg, 0.0) < 12.0, hdg
