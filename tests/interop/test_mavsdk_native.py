"""MAVSDK's new native Python binding (`mavsdk` 4.x: ctypes over libcmavsdk.so, no mavsdk_server) flies
the real vehicle.

The same 14 steps as docs/clients.md and test_mavsdk_grpc.py: connect; health all OK; telemetry
samples; arm; take off to MIS_TAKEOFF_ALT; upload 3 waypoints with speeds, download and compare; run the
mission to the end; get / set / restore a float param; land; in_air false; disarmed.

The synchronous API is used. Its plugin calls block in C with MAVSDK's own retries and timeouts, so
every call runs in a daemon thread joined with a deadline (``call``), and telemetry is read from the
plugins' latest-value getters polled against a deadline (``wait_until``). Nothing here can wait forever.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

import pytest

from tests.interop.conftest import VehicleProc

mavsdk = pytest.importorskip("mavsdk")
if not hasattr(mavsdk, "Mavsdk"):  # the old gRPC package installed under the name `mavsdk`
    pytest.skip("mavsdk is not the native (>=4) binding", allow_module_level=True)

from mavsdk import (  # noqa: E402
    Autopilot,
    ComponentType,
    Configuration,
    LogLevel,
    Mavsdk,
    log_subscribe,
    log_unsubscribe,
)
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan  # noqa: E402
from mavsdk.plugins.param import Param  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry  # noqa: E402

T = TypeVar("T")

TAKEOFF_ALT = 2.5  # the vehicle's MIS_TAKEOFF_ALT default
WP_ALT = 2.5
WP_SPEED = 1.5


class Flight:
    """Context for one run: the vehicle process and MAVSDK's log, quoted in every failure message."""

    def __init__(self, vp: VehicleProc) -> None:
        self.vp = vp
        self.mavsdk_log: list[str] = []
        self._lock = threading.Lock()

    def on_log(self, level: LogLevel, message: str, file: str | None, line: int) -> bool:
        with self._lock:
            self.mavsdk_log.append(f"[{level.name}] {message}")
            del self.mavsdk_log[:-60]
        return True  # keep MAVSDK's own console logging quiet

    def context(self) -> str:
        with self._lock:
            log = "\n".join(self.mavsdk_log[-25:])
        alive = "running" if self.vp.proc.poll() is None else f"exited rc={self.vp.proc.returncode}"
        vehicle = "\n".join(self.vp.log().splitlines()[-25:])
        return f"\n--- vehicle ({alive}) log tail ---\n{vehicle}\n--- MAVSDK log tail ---\n{log}"

    def fail(self, msg: str) -> None:
        raise AssertionError(msg + self.context())

    def call(self, what: str, fn: Callable[..., T], *args: Any, timeout: float = 10.0) -> T:
        """Run a blocking plugin call in a daemon thread; fail if it raises or takes longer than timeout."""
        out: list[Any] = []
        err: list[BaseException] = []

        def run() -> None:
            try:
                out.append(fn(*args))
            except BaseException as e:  # noqa: BLE001 - re-raised in the test thread
                err.append(e)

        th = threading.Thread(target=run, name=f"mavsdk-{what}", daemon=True)
        th.start()
        th.join(timeout)
        if th.is_alive():
            self.fail(f"{what}: no result within {timeout} s")
        if err:
            self.fail(f"{what}: {type(err[0]).__name__}: {err[0]}")
        return out[0]

    def wait_until(self, what: str, get: Callable[[], T], pred: Callable[[T], bool], timeout: float,
                   period: float = 0.05) -> T:
        """Poll get() until pred(value) holds; fail with the last value seen after timeout seconds."""
        deadline = time.monotonic() + timeout
        last: Any = None
        while True:
            last = get()
            if pred(last):
                return last
            if time.monotonic() >= deadline:
                shown = vars(last) if hasattr(last, "__dict__") else last
                self.fail(f"{what}: not reached within {timeout} s, last value {shown!r}")
            if self.vp.proc.poll() is not None:
                self.fail(f"{what}: the vehicle process exited (rc={self.vp.proc.returncode})")
            time.sleep(period)


def waypoint(lat: float, lon: float) -> MissionItem:
    nan = float("nan")
    return MissionItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=WP_ALT, speed_m_s=WP_SPEED,
                       is_fly_through=True, gimbal_pitch_deg=nan, gimbal_yaw_deg=nan,
                       camera_action=MissionItem.CameraAction.NONE, loiter_time_s=nan,
                       camera_photo_interval_s=nan, acceptance_radius_m=1.0, yaw_deg=nan,
                       camera_photo_distance_m=nan, vehicle_action=MissionItem.VehicleAction.NONE)


@pytest.fixture
def native_mavsdk() -> Iterator[Callable[[Flight], Mavsdk]]:
    """A ground-station Mavsdk instance (and the log hook) that is always destroyed at the end."""
    made: list[Mavsdk] = []

    def make(flight: Flight) -> Mavsdk:
        log_subscribe(flight.on_log)
        instance = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        made.append(instance)
        return instance

    yield make
    for instance in made:
        instance.destroy()  # also releases its systems, plugins, subscriptions and the UDP socket
    log_unsubscribe()


def fly(flight: Flight, m: Mavsdk) -> dict[str, Any]:
    seen: dict[str, Any] = {}
    vp = flight.vp

    # 1. connect (bounded 20 s): the UDP listener, then the first system with an autopilot.
    t0 = time.monotonic()
    m.add_any_connection_with_handle(f"udpin://127.0.0.1:{vp.port}")  # raises ConnectionError on failure
    system = flight.call("first_autopilot", m.first_autopilot, 20.0, timeout=25.0)
    if system is None:
        flight.fail("first_autopilot: no autopilot found within 20 s")
    seen["connect_s"] = time.monotonic() - t0
    seen["connected"] = system.is_connected()
    seen["has_autopilot"] = system.has_autopilot()
    seen["autopilot_type"] = system.autopilot_type()
    seen["component_ids"] = system.component_ids()

    telemetry, action, mission, param = Telemetry(system), Action(system), Mission(system), Param(system)

    # 2. health: local, global, home, armable (and the calibration flags, for health_all_ok).
    def health_ok(h: Any) -> bool:
        return h.is_local_position_ok and h.is_global_position_ok and h.is_home_position_ok and h.is_armable

    health = flight.wait_until("health", telemetry.health, health_ok, 20)
    seen["health"] = vars(health)
    seen["health_all_ok"] = flight.wait_until("health_all_ok", telemetry.health_all_ok, bool, 10)

    # 3. telemetry samples: position, attitude, in_air / landed state, home.
    seen["position"] = flight.wait_until("position", telemetry.position,
                                         lambda p: not math.isnan(p.latitude_deg), 5)
    seen["attitude"] = flight.wait_until("attitude", telemetry.attitude_euler,
                                         lambda a: not math.isnan(a.roll_deg), 5)
    seen["landed_before"] = flight.wait_until("landed_state", telemetry.landed_state,
                                              lambda s: s != LandedState.UNKNOWN, 5)
    seen["in_air_before"] = telemetry.in_air()
    home = flight.wait_until("home", telemetry.home, lambda h: not math.isnan(h.latitude_deg), 5)
    seen["home"] = home

    # 4. arm
    flight.call("arm", action.arm)
    seen["armed"] = flight.wait_until("armed", telemetry.armed, bool, 5)

    # 5. take off to MIS_TAKEOFF_ALT; done when the vehicle holds (AUTO.TAKEOFF -> AUTO.LOITER) in the air.
    seen["takeoff_alt"] = flight.call("get_takeoff_altitude", action.get_takeoff_altitude)
    flight.call("takeoff", action.takeoff)
    flight.wait_until("in_air", telemetry.in_air, bool, 10)
    flight.wait_until("altitude near takeoff altitude", telemetry.position,
                      lambda p: p.relative_altitude_m > seen["takeoff_alt"] - 0.2, 30)
    flight.wait_until("hold after takeoff", telemetry.flight_mode, lambda f: f == FlightMode.HOLD, 15)
    seen["takeoff_reached_m"] = telemetry.position().relative_altitude_m
    # HOLD comes in a HEARTBEAT (1 Hz), the landed state in EXTENDED_SYS_STATE (5 Hz): both change in the same
    # period, but the heartbeat can arrive first; MAVLink orders no two messages. Wait for it (bounded).
    seen["landed_after_takeoff"] = flight.wait_until("landed state after takeoff", telemetry.landed_state,
                                                     lambda s: s == LandedState.IN_AIR, 5)

    # 6./7. upload 3 waypoints with speeds (2 m apart around home, 2.5 m relative), download, compare.
    deg_per_m_lat = 1.0 / 111_320.0
    deg_per_m_lon = 1.0 / (111_320.0 * math.cos(math.radians(home.latitude_deg)))
    plan = [waypoint(home.latitude_deg + n * deg_per_m_lat, home.longitude_deg + e * deg_per_m_lon)
            for n, e in ((2.0, 0.0), (2.0, 2.0), (0.0, 2.0))]
    flight.call("set_return_to_launch_after_mission", mission.set_return_to_launch_after_mission, False)
    flight.call("upload_mission", mission.upload_mission, MissionPlan(plan), timeout=20)
    downloaded = flight.call("download_mission", mission.download_mission, timeout=20)
    seen["uploaded"], seen["downloaded"] = plan, downloaded.mission_items

    # 8./9. start the mission, record its progress until finished.
    progress: list[tuple[int, int]] = []
    lock = threading.Lock()

    def on_progress(p: Any, _user_data: Any) -> None:
        with lock:
            progress.append((p.current, p.total))

    sub = mission.subscribe_mission_progress(on_progress)
    try:
        flight.call("start_mission", mission.start_mission)
        flight.wait_until("mission finished", mission.is_mission_finished, bool, 60, period=0.1)
        flight.wait_until("progress (3, 3)", mission.mission_progress,
                          lambda p: (p.current, p.total) == (3, 3), 5)
    finally:
        mission.unsubscribe_mission_progress(sub)
    with lock:
        seen["progress"] = list(dict.fromkeys(progress))  # distinct, in order
    seen["mode_after_mission"] = flight.wait_until("hold after mission", telemetry.flight_mode,
                                                   lambda f: f == FlightMode.HOLD, 10)

    # 10./11. get / set / restore a float param.
    seen["param_before"] = flight.call("get MIS_TAKEOFF_ALT", param.get_param_float, "MIS_TAKEOFF_ALT")
    flight.call("set MIS_TAKEOFF_ALT", param.set_param_float, "MIS_TAKEOFF_ALT", 3.5)
    seen["param_set"] = flight.call("get MIS_TAKEOFF_ALT", param.get_param_float, "MIS_TAKEOFF_ALT")
    flight.call("restore MIS_TAKEOFF_ALT", param.set_param_float, "MIS_TAKEOFF_ALT", seen["param_before"])
    seen["param_restored"] = flight.call("get MIS_TAKEOFF_ALT", param.get_param_float, "MIS_TAKEOFF_ALT")

    # 12.-14. land; in_air false (landed state ON_GROUND); disarmed (auto-disarm, COM_DISARM_LAND).
    flight.call("land", action.land)
    flight.wait_until("landed (ON_GROUND)", telemetry.landed_state, lambda s: s == LandedState.ON_GROUND, 40)
    seen["in_air_after"] = flight.wait_until("in_air false", telemetry.in_air, lambda a: not a, 5)
    seen["alt_after_land"] = telemetry.position().relative_altitude_m
    seen["armed_after"] = flight.wait_until("disarmed", telemetry.armed, lambda a: not a, 20)
    return seen


@pytest.mark.timeout(120)
def test_mavsdk_native_flies_the_vehicle(vehicle_process, native_mavsdk) -> None:  # noqa: ANN001
    vp = vehicle_process()
    flight = Flight(vp)
    m = native_mavsdk(flight)
    assert m.version().startswith("v4"), m.version()
    seen = fly(flight, m)

    assert seen["connect_s"] < 20 and seen["connected"] and seen["has_autopilot"]
    assert seen["autopilot_type"] == Autopilot.PX4
    assert 1 in seen["component_ids"]

    assert seen["health_all_ok"] is True
    home, pos, att = seen["home"], seen["position"], seen["attitude"]
    assert home.latitude_deg == pytest.approx(37.2939, abs=1e-6)
    assert home.longitude_deg == pytest.approx(126.9754, abs=1e-6)
    assert pos.latitude_deg == pytest.approx(home.latitude_deg, abs=1e-5)
    assert pos.relative_altitude_m == pytest.approx(0.0, abs=0.1)
    assert abs(att.roll_deg) < 2.0 and abs(att.pitch_deg) < 2.0
    assert seen["landed_before"] == LandedState.ON_GROUND and seen["in_air_before"] is False

    assert seen["armed"] is True
    assert seen["takeoff_alt"] == pytest.approx(TAKEOFF_ALT)
    assert seen["takeoff_reached_m"] == pytest.approx(TAKEOFF_ALT, abs=0.3)
    assert seen["landed_after_takeoff"] == LandedState.IN_AIR

    assert len(seen["downloaded"]) == 3
    for up, down in zip(seen["uploaded"], seen["downloaded"], strict=True):
        assert down.latitude_deg == pytest.approx(up.latitude_deg, abs=1e-6)
        assert down.longitude_deg == pytest.approx(up.longitude_deg, abs=1e-6)
        assert down.relative_altitude_m == pytest.approx(up.relative_altitude_m, abs=1e-3)
        assert down.speed_m_s == pytest.approx(up.speed_m_s, abs=1e-3)

    progress = seen["progress"]
    assert progress and progress[-1] == (3, 3), progress
    assert all(t == 3 for _, t in progress) and [c for c, _ in progress] == sorted(c for c, _ in progress)
    assert seen["mode_after_mission"] == FlightMode.HOLD

    assert (seen["param_before"], seen["param_set"], seen["param_restored"]) == pytest.approx((2.5, 3.5, 2.5))

    assert seen["in_air_after"] is False
    assert seen["alt_after_land"] == pytest.approx(0.0, abs=0.2)
    assert seen["armed_after"] is False
