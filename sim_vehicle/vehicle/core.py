"""The software vehicle: plant + autopilot + MAVLink services, without I/O.

``Vehicle.tick(wall_s)`` advances one control period and returns the encoded frames to send;
``Vehicle.receive(data, wall_s)`` takes one received datagram (or stream chunk) and returns the encoded
replies. ``sim_vehicle.vehicle.runner`` runs it on asyncio transports and paces it.

The seam: ``Vehicle`` flies whatever plant-side object it is given (``PlantLike``): ``PlantSim`` in
memory for the one-process ``sim-vehicle`` (10 ms periods, the default), or ``sim_vehicle.hil.fc.remote_plant
.RemotePlant`` for ``sim-vehicle autopilot``, which holds the latest state from a simulator (HIL) and
records the command to send. A plant that does not simulate the wind (``simulates_wind`` False) gets no
WIND_COV, no ``SIM_WIND_*`` parameters and no gust command: those belong to whoever runs the physics.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from controllers import ControllerParamError
from link.codec import Codec, Frame
from link.command import CommandRequest, CommandServer
from link.dialect import MAVLinkMessage, mav
from link.frames import DEFAULT_HOME, geodetic_to_enu, ned_to_enu, yaw_ned_to_enu
from link.ftp import FtpResponder
from link.heartbeat import PeerTracker
from link.metadata_server import MetadataServer
from link.mission import MissionServer, MissionSetCurrent, MissionUploaded
from link.params import ParamChanged, ParamServer
from link.profile import LAW_CODES, LAW_PARAM, MAV_CMD_GUST, VEHICLE_COMPID, VEHICLE_SYSID
from link.service import Output, addressed_to_us
from link.signing_session import SigningSession
from link.statustext import StatusTextIds, statustext_messages
from sim_vehicle.autopilot.autopilot import Autopilot
from sim_vehicle.autopilot.geofence import apply_plan_event, plan_check
from sim_vehicle.autopilot.modes import Mode, mode_from_px4
from sim_vehicle.autopilot.params import apply_gain, base_specs, gain_specs, law_name, tunings_for
from sim_vehicle.physics.airframes import MAMBO
from sim_vehicle.physics.params import Airframe, Plant
from sim_vehicle.physics.plant import PlantSim
from sim_vehicle.physics.sensors import SensorNoise
from sim_vehicle.signing import SigningCounters
from sim_vehicle.vehicle.gcs_control import GcsControl
from sim_vehicle.vehicle.seam import PlantLike
from sim_vehicle.vehicle.telemetry import Telemetry
from sim_vehicle.vehicle.wind_control import WIND_PARAM_NAMES, apply_gust_command, apply_wind_param

log = logging.getLogger(__name__)

SYSID, COMPID = VEHICLE_SYSID, VEHICLE_COMPID  # our MAVLink profile's vehicle identity (link.profile)
H_S, N_SUB = 0.01, 5
FORCE = 21196.0  # ARM_DISARM param2: arm or disarm despite the checks (PX4's magic number)
INT32_MAX = 2**31 - 1

#: Commands that only ask for data: accepting one does not give its sender control (``gcs_control``).
DATA_REQUESTS = frozenset({mav.MAV_CMD_REQUEST_MESSAGE, mav.MAV_CMD_SET_MESSAGE_INTERVAL})

#: A command's result: (MAV_RESULT, messages to send after the ACK).
CommandResult = tuple[int, list[MAVLinkMessage]]


@dataclass(frozen=True)
class VehicleConfig:
    law: str = "astrl"
    preset: str = "default"  # a preset name or a preset file (sim_vehicle.presets)
    seed: int = 0
    home: tuple[float, float, float] = DEFAULT_HOME


def _finite(*vals: float) -> bool:
    return all(math.isfinite(v) for v in vals)


class Vehicle:
    """One simulated PX4-profile quadrotor (sysid 1, compid 1)."""

    def __init__(self, config: VehicleConfig, plant: PlantLike | None = None, *, airframe: Airframe = MAMBO,
                 signing: SigningSession | None = None) -> None:
        """``plant`` None: the in-memory Mambo plant (``PlantSim``, 10 ms periods, seeded by ``config.seed``).
        ``airframe``: the model the autopilot's controllers and mixer fly (mass, inertia, arm, b, k, rotor
        limits). ``signing``: MAVLink 2 signing (default: none yet; a SETUP_SIGNING over a trusted link sets it)."""
        self.config = config
        self.airframe = airframe
        tunings = tunings_for(config.preset, airframe)
        self.simulates_wind = plant is None or bool(getattr(plant, "simulates_wind", False))
        specs = base_specs()
        if not self.simulates_wind:
            specs = [s for s in specs if s.name not in WIND_PARAM_NAMES]
        self.signing = signing if signing is not None else SigningSession(clock=time.time)
        self.codec = Codec(sysid=SYSID, compid=COMPID, signing=self.signing)
        self._signing_counters = SigningCounters(self.signing)
        self._rx_trusted = False  # the link the frame being handled came over may send SETUP_SIGNING
        self.accepted_last = 0  # frames the last receive() accepted
        specs = [replace(s, default=LAW_CODES[config.law]) if s.name == LAW_PARAM else s for s in specs]
        self.params = ParamServer(specs + gain_specs(tunings), sysid=SYSID, compid=COMPID)
        self.metadata = MetadataServer(specs + gain_specs(tunings))  # COMPONENT_METADATA + its files over FTP
        if plant is None:
            rng = np.random.default_rng(config.seed)
            plant = PlantSim(plant=Plant(wind_model="linear+quadratic", drag=tunings[config.law].model.drag),
                             rng=rng, noise=SensorNoise(), h_s=H_S, n_sub=N_SUB)
        self.plant: PlantLike = plant
        assert plant is not None
        self.autopilot = Autopilot(tunings=tunings, law=config.law, home=config.home, param=self.params.get,
                                   b=airframe.b, k=airframe.k, omega_min=airframe.omega_min,
                                   omega_max=airframe.omega_max, h_s=plant.h_s)
        self.telemetry = Telemetry(self.autopilot, self.plant, u1_max_n=4 * airframe.b * airframe.omega_max**2,
                                   omega_max_rad_s=airframe.omega_max, wind=self.simulates_wind)
        self.commands = CommandServer(sysid=SYSID, compid=COMPID)
        self._text_ids = StatusTextIds()  # MAVLink 2 chunk ids of STATUSTEXT longer than 50 characters
        self.missions = MissionServer(sysid=SYSID, compid=COMPID, validate=plan_check)  # fence/rally: refused whole
        self.ftp = FtpResponder(sysid=SYSID, compid=COMPID, files=self.metadata.files)
        self.peers = PeerTracker(own_sysid=SYSID, own_compid=COMPID)
        self.gcs = GcsControl()  # whose HEARTBEAT keeps the GCS-loss failsafe quiet (the station in control)
        self.autopilot.x_meas = self.plant.measure()
        # dispatch tables: received message name (or its "MISSION_"/"PARAM_" family) -> handler; command id ->
        # handler. A plant without wind has no gust command: the simulator's component answers it.
        self._on_message: dict[str, Callable[[Frame, float, Output], None]] = {
            "HEARTBEAT": self._on_heartbeat, "COMMAND_LONG": self._on_command, "COMMAND_INT": self._on_command,
            "MISSION_": self._on_mission, "PARAM_": self._on_param, "FILE_TRANSFER_PROTOCOL": self._on_ftp,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_offboard, "PING": self._on_ping,
            "SETUP_SIGNING": self._on_setup_signing,
        }  # REQUEST_DATA_STREAM is ignored, as PX4 does (MAVProxy sends it every 15 s)
        self._commands: dict[int, Callable[[CommandRequest], CommandResult]] = {
            mav.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm, mav.MAV_CMD_NAV_TAKEOFF: self._cmd_takeoff,
            mav.MAV_CMD_NAV_LAND: self._cmd_land, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._cmd_rtl,
            mav.MAV_CMD_DO_SET_MODE: self._cmd_set_mode, mav.MAV_CMD_MISSION_START: self._cmd_mission_start,
            mav.MAV_CMD_DO_REPOSITION: self._cmd_reposition, mav.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_interval,
            mav.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
        }
        if self.simulates_wind:
            self._commands[MAV_CMD_GUST] = self._cmd_gust

    @property
    def t_s(self) -> float:
        return self.plant.t_s

    @property
    def gcs_heartbeat_wall_s(self) -> float | None:
        """The GCS HEARTBEAT the failsafe watches (``sim_vehicle.vehicle.gcs_control``), wall s."""
        return self.gcs.last_heartbeat_wall_s

    # ------------------------------------------------------------------ time
    def tick(self, wall_s: float) -> list[bytes]:
        """One control period of simulation time: ``control`` then ``report``."""
        self.control(wall_s)
        return self.report(wall_s)

    def tick_split(self, wall_s: float) -> tuple[list[bytes], list[bytes]]:
        """``tick`` with its frames apart: (telemetry, answers). Telemetry may be packed into shared datagrams;
        answers (the autopilot's events and status texts, the services' timers: parameter streaming, mission
        re-requests, command progress) go out alone (``sim_vehicle.vehicle.runner``)."""
        self.control(wall_s)
        return self.report_split(wall_s)

    def control(self, wall_s: float) -> None:
        """The control law and the plant's step (under HIL: the motor command to send)."""
        x_meas = self.plant.measure()
        self.autopilot.set_period(self.plant.h_s)
        w_sq = self.autopilot.step(self.plant.t_s, x_meas, wall_s, self.gcs_heartbeat_wall_s)
        self.plant.step(w_sq)

    def report(self, wall_s: float) -> list[bytes]:
        """What the last ``control`` leaves to send: telemetry due, the autopilot's messages and status texts,
        the protocol services' timers. Encoded frames."""
        telemetry, answers = self.report_split(wall_s)
        return answers + telemetry

    def report_split(self, wall_s: float) -> tuple[list[bytes], list[bytes]]:
        """``report`` as (telemetry, answers), each encoded in send order."""
        due = self.telemetry.due(self.plant.t_s)
        self._signing_report(wall_s)
        out = self._drain()
        out.messages.extend(self._signing_counters.due(wall_s, int(self.plant.t_s * 1000)))
        for s in (self.missions, self.params, self.commands):
            if hasattr(s, "poll"):
                out.extend(s.poll(wall_s))  # protocol timers run on the link's clock, not the physics'
        answers = [self.codec.encode(m) for m in out.messages]  # encoded first: sent first, in sequence order
        return [self.codec.encode(m) for m in due], answers

    # ------------------------------------------------------------------ input
    def receive(self, data: bytes, wall_s: float, *, datagram: bool = True, address: object | None = None,
                link: object = None, trusted: bool = False) -> list[bytes]:
        """One received datagram (or stream chunk) from ``link`` (a label for the signing counters); ``trusted``:
        it came over a link that may send SETUP_SIGNING (``sim_vehicle.signing.TrustedLinks``). Frames the
        signing policy refuses are dropped whole (as PX4 does), except a SETUP_SIGNING over a trusted link."""
        frames = self.codec.decode_datagram(data, link) if datagram else self.codec.decode(data, link)
        if trusted:  # the physical-access path: a trusted link may set or rotate the key unsigned
            for f, verdict in self.codec.rejected_frames:
                if f.name == "SETUP_SIGNING":
                    self.signing.accept_anyway(verdict, link)
                    self.codec.stats.rejected -= 1
                    frames.append(f)
        self._rx_trusted = trusted
        self.accepted_last = len(frames)  # frames of this datagram that act (the runner then learns the peer)
        out: list[MAVLinkMessage] = []
        for frame in frames:
            try:
                out.extend(self.handle_frame(frame, wall_s, address))
            except Exception:  # a bug must not take the vehicle down; it is logged and counted
                log.exception("error while handling %s", frame.name)
                self.codec.stats.bad += 1
        return [self.codec.encode(m) for m in out]

    def receive_routed(self, frame: Frame, wall_s: float, *, link: object = "routed") -> list[MAVLinkMessage]:
        """A ground station's frame that another component decoded and routed to us (a simulator's serial link,
        ``sim_vehicle.hil.fc.client``): the signing policy decides as for our own links, and it is never trusted
        with SETUP_SIGNING (it came from the network side)."""
        verdict = self.signing.check(frame.raw, link)
        if verdict is not None and not verdict.accepted:
            self.codec.stats.rejected += 1
            return []
        self._rx_trusted = False
        return self.handle_frame(frame, wall_s, None)

    def handle_frame(self, frame: Frame, wall_s: float, address: object | None = None) -> list[MAVLinkMessage]:
        """One decoded frame: its handler by name (``_on_message``); returns the replies."""
        self.peers.handle(frame, self.plant.t_s, address)
        name = frame.name
        handler = self._on_message.get(name) or self._on_message.get(name.partition("_")[0] + "_")
        out = Output()
        if handler is not None:
            handler(frame, wall_s, out)
        out.extend(self._drain())
        return out.messages

    def _on_heartbeat(self, frame: Frame, wall_s: float, out: Output) -> None:
        if frame.msg.type == mav.MAV_TYPE_GCS:
            self.gcs.heartbeat((frame.src_system, frame.src_component), wall_s)

    def _on_command(self, frame: Frame, wall_s: float, out: Output) -> None:
        res = self.commands.handle(frame, wall_s)  # dedupe window: the client's retries are wall time
        out.extend(res)
        for ev in res.events:
            if isinstance(ev, CommandRequest):
                out.extend(self._command(ev, wall_s))

    def _on_mission(self, frame: Frame, wall_s: float, out: Output) -> None:
        res = self.missions.handle(frame, wall_s)
        out.extend(res)
        for ev in res.events:
            if isinstance(ev, MissionUploaded) and ev.mission_type == mav.MAV_MISSION_TYPE_MISSION:
                self.autopilot.set_mission(ev.items)
                self.gcs.took_control((frame.src_system, frame.src_component))
            elif isinstance(ev, MissionSetCurrent):
                self.autopilot.set_current(ev.seq)
            else:  # fence and rally uploads and clears (sim_vehicle.autopilot.geofence)
                apply_plan_event(self.autopilot, ev)

    def _on_param(self, frame: Frame, wall_s: float, out: Output) -> None:
        res = self.params.handle(frame, wall_s)
        out.extend(res)
        for ev in res.events:
            if isinstance(ev, ParamChanged):
                out.extend(self._param_changed(ev))

    def _on_ftp(self, frame: Frame, wall_s: float, out: Output) -> None:
        out.extend(self.ftp.handle(frame, wall_s))

    def _on_offboard(self, frame: Frame, wall_s: float, out: Output) -> None:
        if self._offboard(frame.msg, wall_s):
            self.gcs.took_control((frame.src_system, frame.src_component))

    def _on_ping(self, frame: Frame, wall_s: float, out: Output) -> None:
        msg = frame.msg
        if msg.target_system == 0:
            out.messages.append(mav.MAVLink_ping_message(msg.time_usec, msg.seq, frame.src_system, frame.src_component))

    def _on_setup_signing(self, frame: Frame, wall_s: float, out: Output) -> None:
        m = frame.msg
        if not addressed_to_us(m.target_system, m.target_component, SYSID, COMPID):
            return
        res = self.signing.setup(bytes(m.secret_key), int(m.initial_timestamp), trusted=self._rx_trusted)
        log.info("%s (from %d/%d)", res.text, frame.src_system, frame.src_component)
        self.autopilot.say(res.text, mav.MAV_SEVERITY_NOTICE if res.accepted else mav.MAV_SEVERITY_WARNING)

    def _signing_report(self, wall_s: float) -> None:
        """The frames the signing policy refused, as one STATUSTEXT at most every 10 s."""
        if self.signing.active:
            text = self.signing.report_due(wall_s)
            if text is not None:
                self.autopilot.say(text, mav.MAV_SEVERITY_WARNING)

    def _drain(self) -> Output:
        out = Output()
        out.messages.extend(self.autopilot.messages)  # type: ignore[arg-type]
        self.autopilot.messages.clear()
        for st in self.autopilot.statustexts:
            out.messages.extend(statustext_messages(st.severity, st.text, self._text_ids.next()))
        self.autopilot.statustexts.clear()
        return out

    # ------------------------------------------------------------------ parameters
    def _param_changed(self, ev: ParamChanged) -> Output:
        out = Output()
        ap = self.autopilot
        if ev.name == "CTL_LAW":
            ap.set_law(law_name(ev.new))
        elif self.simulates_wind and apply_wind_param(self.plant, ev.name, self.params.get):  # type: ignore[arg-type]
            pass
        else:
            try:
                tunings = apply_gain(ap.tunings, ev.name, ev.new)
            except ControllerParamError as exc:
                ap.say(f"{ev.name} rejected: {exc}"[:50], mav.MAV_SEVERITY_WARNING)
                out.extend(self.params.set(ev.name, ev.old))
                return out
            if tunings is not None:
                ap.set_tunings(tunings)
        return out

    # ------------------------------------------------------------------ offboard
    def _offboard(self, msg: MAVLinkMessage, wall_s: float) -> bool:
        """A SET_POSITION_TARGET_LOCAL_NED; True when it was taken as a set-point."""
        if not addressed_to_us(msg.target_system, msg.target_component, SYSID, COMPID):
            return False
        if msg.coordinate_frame not in (mav.MAV_FRAME_LOCAL_NED,):
            return False
        mask = int(msg.type_mask)
        pos = vel = None
        if not mask & 0b111:
            p = np.array([msg.x, msg.y, msg.z], dtype=float)
            if not np.all(np.isfinite(p)):
                return False
            pos = ned_to_enu(p)
        if not mask & 0b111000:
            v = np.array([msg.vx, msg.vy, msg.vz], dtype=float)
            if not np.all(np.isfinite(v)):
                return False
            vel = ned_to_enu(v)
        if pos is None and vel is None:
            return False
        yaw = None
        if not mask & 0x400 and math.isfinite(msg.yaw):
            yaw = yaw_ned_to_enu(float(msg.yaw))
        self.autopilot.offboard_setpoint(pos, vel, yaw, wall_s)
        return True

    # ------------------------------------------------------------------ commands
    def _command(self, req: CommandRequest, wall_s: float) -> Output:
        result, extra = self.execute(req, wall_s)
        if result == mav.MAV_RESULT_ACCEPTED and req.command not in DATA_REQUESTS:
            self.gcs.took_control((req.src_system, req.src_component))
        out = self.commands.ack(req, result, wall_s)
        out.messages.extend(extra)
        return out

    def execute(self, req: CommandRequest, wall_s: float) -> CommandResult:
        """Run one command by its handler in ``_commands``; returns (MAV_RESULT, messages to send after the ACK)."""
        handler = self._commands.get(req.command)
        if handler is None:
            return mav.MAV_RESULT_UNSUPPORTED, []
        if any(math.isinf(v) for v in req.params):  # NaN may mean "default / current"; ±inf never means anything
            return mav.MAV_RESULT_DENIED, []
        return handler(req)

    def _cmd_arm(self, req: CommandRequest) -> CommandResult:
        p = req.params
        if not _finite(p[0]) or p[0] not in (0.0, 1.0):
            return mav.MAV_RESULT_DENIED, []
        return self.autopilot.arm(p[0] == 1.0, force=p[1] == FORCE), []

    def _cmd_takeoff(self, req: CommandRequest) -> CommandResult:
        return self.autopilot.start_takeoff(req.params[6]), []

    def _cmd_land(self, req: CommandRequest) -> CommandResult:
        return self.autopilot.set_mode(Mode.LAND), []

    def _cmd_rtl(self, req: CommandRequest) -> CommandResult:
        return self.autopilot.set_mode(Mode.RTL), []

    def _cmd_set_mode(self, req: CommandRequest) -> CommandResult:
        ap, p = self.autopilot, req.params
        if not _finite(p[0], p[1]) or not int(p[0]) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mav.MAV_RESULT_DENIED, []
        sub = int(p[2]) if _finite(p[2]) else 0
        mode = mode_from_px4(int(p[1]), sub)
        if mode is None:
            ap.say(f"Mode {int(p[1])}/{sub} not supported", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_DENIED, []
        return ap.set_mode(mode), []

    def _cmd_mission_start(self, req: CommandRequest) -> CommandResult:
        first = req.params[0]
        return self.autopilot.start_mission(int(first) if _finite(first) else 0), []

    def _cmd_reposition(self, req: CommandRequest) -> CommandResult:
        return self._reposition(req), []

    def _cmd_interval(self, req: CommandRequest) -> CommandResult:
        p = req.params
        if not _finite(p[0], p[1]):
            return mav.MAV_RESULT_DENIED, []
        ok = self.telemetry.set_interval(int(p[0]), p[1])
        return (mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_UNSUPPORTED), []

    def _cmd_request_message(self, req: CommandRequest) -> CommandResult:
        p = req.params
        meta = self.metadata.answer(int(p[0]), int(self.plant.t_s * 1000)) if _finite(p[0]) else None
        if meta is not None:
            return mav.MAV_RESULT_ACCEPTED, meta
        if not _finite(p[0]) or int(p[0]) not in self.telemetry.builders:
            return mav.MAV_RESULT_UNSUPPORTED, []
        return mav.MAV_RESULT_ACCEPTED, self.telemetry.builders[int(p[0])]()

    def _cmd_gust(self, req: CommandRequest) -> CommandResult:
        return self._gust(req.params), []

    def _reposition(self, req: CommandRequest) -> int:
        """DO_REPOSITION: COMMAND_LONG carries lat/lon in degrees and an AMSL altitude (PX4); COMMAND_INT
        carries lat/lon in degE7 (INT32_MAX = keep) and an altitude in its frame's reference."""
        ap, p = self.autopilot, req.params
        lat, lon, alt = p[4], p[5], p[6]
        relative_alt = False
        if req.is_int:
            if req.frame not in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                 mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
                return mav.MAV_RESULT_DENIED
            keep = req.x == INT32_MAX or req.y == INT32_MAX
            lat, lon = (math.nan, math.nan) if keep else (req.x * 1e-7, req.y * 1e-7)
            relative_alt = req.frame in (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
        target = ap.sp.pos.copy()
        if _finite(lat, lon) and abs(lat) <= 90.0 and abs(lon) <= 180.0:
            e, n, _ = geodetic_to_enu(lat, lon, ap.home[2], ap.home)
            target[0], target[1] = e, n
        elif not (math.isnan(lat) and math.isnan(lon)):
            return mav.MAV_RESULT_DENIED
        if _finite(alt):
            target[2] = alt if relative_alt else alt - ap.home[2]
        elif not math.isnan(alt):
            return mav.MAV_RESULT_DENIED
        yaw = None
        if _finite(p[3]):
            yaw = yaw_ned_to_enu(math.radians(p[3]))
        elif not math.isnan(p[3]):
            return mav.MAV_RESULT_DENIED
        return ap.reposition(target, yaw)

    def _gust(self, p: tuple[float, ...]) -> int:
        """MAV_CMD_GUST (``sim_vehicle.vehicle.wind_control.apply_gust_command``), announced by STATUSTEXT."""
        res = apply_gust_command(self.plant, p)  # type: ignore[arg-type]
        self.autopilot.say(res.text, mav.MAV_SEVERITY_WARNING if res.warning else mav.MAV_SEVERITY_INFO)
        return mav.MAV_RESULT_ACCEPTED if res.accepted else mav.MAV_RESULT_DENIED
