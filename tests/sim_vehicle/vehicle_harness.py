"""An in-memory ground station for the sans-IO ``Vehicle`` (h11's ConnectionPair style): no process, no
socket.

``GroundLink`` joins a ``sim_vehicle.vehicle.Vehicle`` to a ``link.codec.Codec`` of its own (system 255,
component 190, a ground station) and a fake wall clock. It uses only what ``sim_vehicle.vehicle.runner``
uses: ``Vehicle(config)``, ``vehicle.receive(bytes, wall_s)`` for a datagram from the ground station,
``vehicle.tick(wall_s)`` for one control period (``H_S`` of simulation time) and ``vehicle.t_s``.
Everything the tests learn about the vehicle comes back as decoded MAVLink, as a ground station sees it.

The wall clock is fake: it starts at ``wall0_s`` and advances ``H_S / speed`` per tick (``speed`` 2: two
simulation seconds per wall second), plus whatever ``advance_wall`` adds. Wall times are computed from the
tick count, not accumulated, so a test can name the exact tick a wall-time rule must fire on.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from link.codec import Codec, Frame
from link.dialect import MAVLinkMessage, mav
from link.mission import MissionClient, MissionItem, MissionUploadDone
from link.params.values import decode_value, encode_value
from link.statustext import StatusTextJoiner
from sim_vehicle.vehicle.core import H_S, Vehicle, VehicleConfig

GCS_SYSID, GCS_COMPID = 255, 190
VEHICLE_SYSID, VEHICLE_COMPID = 1, 1
NAN = math.nan
FORCE = 21196.0  # MAV_CMD_COMPONENT_ARM_DISARM param2 that forces (PX4's magic number)
# custom_mode of the PX4 modes the tests look for (main << 16 | sub << 24)
AUTO_TAKEOFF, AUTO_LOITER, AUTO_MISSION, AUTO_LAND = (4 << 16 | 2 << 24, 4 << 16 | 3 << 24, 4 << 16 | 4 << 24,
                                                      4 << 16 | 6 << 24)
POSCTL, OFFBOARD = 3 << 16, 6 << 16
MAIN_POSCTL, MAIN_OFFBOARD = 3, 6


@dataclass(frozen=True)
class Received:
    """One message from the vehicle, with the simulation and fake wall time of the call that produced it."""

    frame: Frame
    t_s: float
    wall_s: float

    @property
    def name(self) -> str:
        return self.frame.name

    @property
    def msg(self) -> MAVLinkMessage:
        return self.frame.msg


class GroundLink:
    """A ground station wired to a vehicle in memory, with a fake wall clock (see the module docstring).

    ``heartbeat_period_s``: while not None, a GCS HEARTBEAT is sent before each tick at which that much wall
    time has passed since the last one (the first with the first tick). ``log``: every message the vehicle
    sent.
    """

    def __init__(self, config: VehicleConfig | None = None, *, speed: float = 1.0, wall0_s: float = 1000.0,
                 heartbeat_period_s: float | None = None) -> None:
        self.vehicle = Vehicle(config or VehicleConfig())
        self.codec = Codec(sysid=GCS_SYSID, compid=GCS_COMPID)
        self.speed = speed
        self.wall0_s = wall0_s
        self.ticks = 0
        self._wall_extra_s = 0.0
        self.heartbeat_period_s = heartbeat_period_s
        self.last_heartbeat_wall_s: float | None = None
        self.heartbeat_type = mav.MAV_TYPE_GCS
        self.log: list[Received] = []
        self.before_tick: list[Callable[[GroundLink], None]] = []  # called before each tick (set-points)

    # ------------------------------------------------------------------ clock
    @property
    def wall_s(self) -> float:
        return self.wall0_s + self.ticks * H_S / self.speed + self._wall_extra_s

    @property
    def tick_wall_s(self) -> float:
        """Fake wall time between two ticks."""
        return H_S / self.speed

    @property
    def t_s(self) -> float:
        return self.vehicle.t_s

    def advance_wall(self, dt_s: float) -> None:
        """Move the wall clock on without simulating (a stalled ground station, a suspended laptop)."""
        self._wall_extra_s += dt_s

    # ------------------------------------------------------------------ wire
    def _decode(self, datagrams: Iterable[bytes]) -> list[Received]:
        t_s, wall_s = self.vehicle.t_s, self.wall_s
        out = [Received(f, t_s, wall_s) for d in datagrams for f in self.codec.decode_datagram(d)]
        self.log.extend(out)
        return out

    def send(self, msg: MAVLinkMessage) -> list[Received]:
        """One datagram to the vehicle; returns its immediate replies (decoded)."""
        return self._decode(self.vehicle.receive(self.codec.encode(msg), self.wall_s))

    def tick(self) -> list[Received]:
        """One control period: the clock moves on, the ground station's periodic traffic goes out, the
        vehicle ticks."""
        self.ticks += 1
        hb = self.heartbeat_period_s
        if hb is not None and (self.last_heartbeat_wall_s is None
                               or self.wall_s - self.last_heartbeat_wall_s >= hb - 1e-9):
            self.gcs_heartbeat()
        for f in self.before_tick:
            f(self)
        return self._decode(self.vehicle.tick(self.wall_s))

    def step(self, n: int) -> list[Received]:
        out: list[Received] = []
        for _ in range(n):
            out.extend(self.tick())
        return out

    def step_s(self, sim_s: float) -> list[Received]:
        """Step for ``sim_s`` of simulation time (rounded to whole periods)."""
        return self.step(round(sim_s / H_S))

    def step_until(self, pred: Callable[[Received], bool], *, max_s: float, what: str) -> Received:
        """Tick until the vehicle sends a message for which ``pred`` holds; fail after ``max_s`` of
        simulation time."""
        for _ in range(round(max_s / H_S)):
            for r in self.tick():
                if pred(r):
                    return r
        raise AssertionError(f"no {what} within {max_s} s of simulation time (t = {self.t_s:.2f} s); "
                             f"status texts: {self.statustexts()[-8:]}")

    def until_text(self, needle: str, *, max_s: float) -> Received:
        """Tick until a STATUSTEXT containing ``needle`` (any case)."""
        return self.step_until(lambda r: r.name == "STATUSTEXT" and needle.lower() in text(r).lower(),
                               max_s=max_s, what=f"STATUSTEXT '{needle}'")

    # ------------------------------------------------------------------ what came back
    def received(self, name: str, since: int = 0) -> list[Received]:
        """Messages called ``name`` in ``log[since:]``."""
        return [r for r in self.log[since:] if r.name == name]

    def last(self, name: str) -> Received:
        for r in reversed(self.log):
            if r.name == name:
                return r
        raise AssertionError(f"the vehicle has sent no {name}")

    def latest(self, name: str) -> MAVLinkMessage:
        """A fresh ``name``: ticks until the vehicle sends one (at most 2 s of simulation time)."""
        mark = len(self.log)
        r = self.step_until(lambda r: r.name == name, max_s=2.0, what=name)
        assert self.log.index(r, mark) >= mark
        return r.msg

    def statustexts(self, since: int = 0) -> list[str]:
        """Whole texts, as a ground station shows them (MAVLink 2 chunks of a long one joined)."""
        joiner = StatusTextJoiner()
        texts = (joiner.feed(r.msg) for r in self.received("STATUSTEXT", since))
        return [t for t in texts if t is not None]

    # ------------------------------------------------------------------ ground-station actions
    def gcs_heartbeat(self) -> None:
        self.send(mav.MAVLink_heartbeat_message(self.heartbeat_type, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        self.last_heartbeat_wall_s = self.wall_s

    def command(self, command: int, *params: float) -> int:
        """COMMAND_LONG (params padded with NaN to 7, confirmation 0: a new command); returns the ACK's
        result."""
        p = list(params) + [NAN] * (7 - len(params))
        replies = self.send(mav.MAVLink_command_long_message(VEHICLE_SYSID, VEHICLE_COMPID, command, 0, *p))
        acks = [r.msg for r in replies if r.name == "COMMAND_ACK" and r.msg.command == command]
        assert len(acks) == 1, f"command {command}: {len(acks)} COMMAND_ACKs in {[r.name for r in replies]}"
        return int(acks[0].result)

    def request(self, msg_id: int) -> MAVLinkMessage:
        """MAV_CMD_REQUEST_MESSAGE: the vehicle's current ``msg_id`` message, sent right after the ACK."""
        replies = self.send(mav.MAVLink_command_long_message(
            VEHICLE_SYSID, VEHICLE_COMPID, mav.MAV_CMD_REQUEST_MESSAGE, 0, msg_id, *[NAN] * 6))
        ack = [r.msg for r in replies if r.name == "COMMAND_ACK"]
        assert ack and ack[0].result == mav.MAV_RESULT_ACCEPTED, [r.name for r in replies]
        found = [r.msg for r in replies if r.frame.msg_id == msg_id]
        assert len(found) == 1, [r.name for r in replies]
        return found[0]

    def heartbeat(self) -> MAVLinkMessage:
        return self.request(mav.MAVLINK_MSG_ID_HEARTBEAT)

    def armed(self) -> bool:
        return bool(self.heartbeat().base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)

    def landed_state(self) -> int:
        return int(self.request(mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE).landed_state)

    def param_type(self, name: str) -> int:
        replies = self.send(mav.MAVLink_param_request_read_message(
            VEHICLE_SYSID, VEHICLE_COMPID, name.encode(), -1))
        values = [r.msg for r in replies if r.name == "PARAM_VALUE"]
        assert values, f"no PARAM_VALUE for {name}: {[r.name for r in replies]}"
        return int(values[0].param_type)

    def set_param(self, name: str, value: float) -> float:
        """PARAM_SET in the parameter's own type; returns the value the vehicle's PARAM_VALUE echoes."""
        ptype = self.param_type(name)
        replies = self.send(mav.MAVLink_param_set_message(VEHICLE_SYSID, VEHICLE_COMPID, name.encode(),
                                                          encode_value(value, ptype), ptype))
        values = [r.msg for r in replies if r.name == "PARAM_VALUE"]
        assert values, f"no PARAM_VALUE after PARAM_SET {name}: {[r.name for r in replies]}"
        return decode_value(float(values[-1].param_value), int(values[-1].param_type))

    def set_mode(self, main: int, sub: int = 0) -> int:
        return self.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)

    def arm(self, arm: bool = True, *, force: bool = False) -> int:
        return self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0, FORCE if force else 0.0)

    def fly_to_hover(self, *, max_s: float = 15.0) -> None:
        """Arm, take off to MIS_TAKEOFF_ALT and wait for 'Takeoff complete' (the vehicle then holds)."""
        assert self.arm() == mav.MAV_RESULT_ACCEPTED, self.statustexts()
        assert self.command(mav.MAV_CMD_NAV_TAKEOFF) == mav.MAV_RESULT_ACCEPTED, self.statustexts()
        self.until_text("Takeoff complete", max_s=max_s)

    def offboard_setpoint(self, north_m: float, east_m: float, down_m: float) -> None:
        """SET_POSITION_TARGET_LOCAL_NED, position only."""
        mask = 0b111000 | 0b111000000 | 0x400 | 0x800  # ignore velocity, acceleration, yaw, yaw rate
        self.send(mav.MAVLink_set_position_target_local_ned_message(
            0, VEHICLE_SYSID, VEHICLE_COMPID, mav.MAV_FRAME_LOCAL_NED, mask, north_m, east_m, down_m,
            0, 0, 0, 0, 0, 0, 0, 0))

    def upload_mission(self, items: Sequence[MissionItem]) -> int:
        """Upload through ``link.mission.MissionClient`` (sans-IO), each of its messages a datagram and
        each reply fed back at once; returns the MISSION_ACK type the upload ended with."""
        client = MissionClient(sysid=GCS_SYSID, compid=GCS_COMPID, target_system=VEHICLE_SYSID,
                               target_component=VEHICLE_COMPID)
        pending = list(client.upload(items, self.wall_s).messages)
        for _ in range(10 * len(items) + 10):
            if not pending:
                break
            msg = pending.pop(0)
            for r in self.send(msg):
                out = client.handle(r.frame, self.wall_s)
                pending.extend(out.messages)
                for ev in out.events:
                    if isinstance(ev, MissionUploadDone):
                        return int(ev.result)
        raise AssertionError(f"mission upload did not finish; progress {client.progress}")


def text(r: Received) -> str:
    t = r.msg.text
    return t.decode(errors="replace").rstrip("\0") if isinstance(t, bytes) else str(t).rstrip("\0")


def position_ned(link: GroundLink) -> tuple[float, float, float]:
    """The newest LOCAL_POSITION_NED (m) the vehicle sent."""
    m = link.last("LOCAL_POSITION_NED").msg
    return float(m.x), float(m.y), float(m.z)


__all__ = ["AUTO_LAND", "AUTO_LOITER", "AUTO_MISSION", "AUTO_TAKEOFF", "FORCE", "GCS_COMPID", "GCS_SYSID",
           "GroundLink", "H_S", "MAIN_OFFBOARD", "MAIN_POSCTL", "NAN", "OFFBOARD", "POSCTL", "Received",
           "position_ned", "text"]
