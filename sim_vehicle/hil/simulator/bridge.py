"""The HIL bridge, sans-IO: our plant and sensor models as the simulator side of PX4's simulator API.

Two links: the **flight controller** (``receive_fc``; PX4 SITL over TCP, a board over serial, our own
autopilot) and the **ground stations** (``receive_gcs``). Every method takes bytes and a wall time and
returns a ``BridgeOutput`` (encoded frames for each side); ``step`` advances the plant one 4 ms period and
emits HIL_SENSOR (+ HIL_GPS, HIL_STATE_QUATERNION, WIND_COV when due; the ground stations get WIND_COV and
the ground truth as HIL_STATE_QUATERNION at 10 Hz); ``poll`` runs the wall-clock
timers (the bridge's HEARTBEAT, parameter lists, the silent-controller watchdog). ``hil.simulator.runner`` does the I/O.
The ground-station side (its services, MAVLink 2 signing, what HITL routing forwards) is ``hil.simulator.gcs_side``;
the controller link is never signed.

Lockstep (docs/hil.md), one table::

    phase      event                                   next       effect
    NO_FC      fc_connected                            FREE_RUN   clock continues, decoder reset
    FREE_RUN   step                                    FREE_RUN   (always ready: sensors flow unanswered)
    FREE_RUN   HIL_ACTUATOR_CONTROLS                   LOCKSTEP   as below
    LOCKSTEP   step                                    LOCKSTEP   awaiting the reply to this HIL_SENSOR
    LOCKSTEP   HIL_ACTUATOR_CONTROLS, current          LOCKSTEP   new command, ready to step once
    LOCKSTEP   HIL_ACTUATOR_CONTROLS, stale            LOCKSTEP   counted, dropped
    LOCKSTEP   no reply for 1 s of wall time (poll)    LOCKSTEP   reported once; ready to step once more
    any        fc_connected (a new controller)         FREE_RUN   plant state kept
    any        fc_disconnected                         NO_FC      plant paused

A reply is *stale* when its ``time_usec`` is that of an older HIL_SENSOR of this connection (first sent ≤
t < last sent): it answers a sensor sent in free-run before the controller caught up. A controller echoes the
time of the HIL_SENSOR it answers (PX4 does, lag 0 µs); one with any other clock gets a step per reply.
"""

from __future__ import annotations

import enum
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from link.codec import Codec, Frame
from link.command import CommandServer
from link.dialect import MAVLinkMessage, mav
from link.frames import DEFAULT_HOME
from link.params import ParamServer
from link.profile import BRIDGE_COMPID, VEHICLE_SYSID
from link.signing_session import SigningSession
from sim_vehicle.errors import SimParamError
from sim_vehicle.hil.motors import motor_command
from sim_vehicle.hil.simulator.gcs_side import GcsSide
from sim_vehicle.hil.simulator.messages import hil_gps, hil_sensor, hil_state_quaternion, wind_cov
from sim_vehicle.physics.airframes import AIRFRAMES
from sim_vehicle.physics.params import Plant
from sim_vehicle.physics.plant import PlantSim
from sim_vehicle.physics.sensors import SensorSpec, SensorSuite

log = logging.getLogger(__name__)

STEP_USEC = 4000  # one plant step per HIL_SENSOR: 250 Hz of simulation time (PX4's IMU_INTEG_RATE)
H_S, N_SUB = STEP_USEC * 1e-6, 2  # s; two 2 ms ODE3 sub-steps, as the vehicle's 2 ms (stiff Mambo)
GPS_EVERY = 25  # steps: HIL_GPS at 10 Hz of simulation time
WIND_EVERY = 25  # steps: WIND_COV at 10 Hz of simulation time
STATE_DEFAULT_INTERVAL_USEC = 20_000  # HIL_STATE_QUATERNION before (or at interval 0 of) SET_MESSAGE_INTERVAL
SILENT_S = 1.0  # wall s without a reply in lockstep before the controller is reported silent
HARD_TOUCHDOWN_M_S = 2.0  # m/s: touching down faster is reported (a normal landing descends at 0.7 m/s)
_WARN_FIRST = 5  # bad-input warnings logged one by one, then every 1000th


class HilError(SimParamError):
    """A bridge setting is invalid (unknown airframe, ...)."""


class Phase(enum.Enum):
    NO_FC = "no flight controller"
    FREE_RUN = "free-run"
    LOCKSTEP = "lockstep"


@dataclass(frozen=True, kw_only=True)
class BridgeConfig:
    """airframe: "mambo" | "iris"; seed: wind and sensor noise; home: (lat deg, lon deg, alt m AMSL);
    utc_start_usec: Unix time of simulation time 0 (HIL_GPS.time_usec); route: forward every non-HIL message
    between the controller and the ground stations (serial HITL)."""

    airframe: str = "mambo"
    seed: int = 0
    home: tuple[float, float, float] = DEFAULT_HOME
    utc_start_usec: int = 0
    route: bool = False
    sensors: SensorSpec | None = None


@dataclass
class BridgeStats:
    """Counters (each bad input is also logged)."""

    sensors_sent: int = 0
    replies: int = 0
    stale_replies: int = 0
    extra_replies: int = 0  # a second reply to the same HIL_SENSOR (updates the command, no step)
    refused_controls: int = 0  # NaN/inf motor values: command not used
    clamped_controls: int = 0  # motor values outside [0, 1]: clamped
    connects: int = 0
    silences: int = 0
    routed_to_gcs: int = 0
    routed_to_fc: int = 0
    hard_touchdowns: int = 0  # hit the ground faster than HARD_TOUCHDOWN_M_S


@dataclass
class BridgeOutput:
    """Encoded frames for the flight controller and for every ground-station link."""

    to_fc: list[bytes] = field(default_factory=list)
    to_gcs: list[bytes] = field(default_factory=list)

    def extend(self, other: BridgeOutput) -> BridgeOutput:
        self.to_fc.extend(other.to_fc)
        self.to_gcs.extend(other.to_gcs)
        return self


class Bridge:
    """Plant + sensors + the lockstep state machine. ``time_usec`` is simulation time of the last HIL_SENSOR."""

    def __init__(self, config: BridgeConfig, *, signing: SigningSession | None = None) -> None:
        """``signing``: the ground-station side's MAVLink 2 signing (``gcs_side``; default none yet: a
        SETUP_SIGNING over a trusted link sets it). The controller link is never signed."""
        if config.airframe not in AIRFRAMES:
            raise HilError(f"unknown airframe {config.airframe!r}; choose from {', '.join(AIRFRAMES)}")
        self.config = config
        self.airframe = AIRFRAMES[config.airframe]
        wind_rng, sensor_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(config.seed).spawn(2))
        self.plant = PlantSim(plant=Plant(airframe=self.airframe, wind_model="linear+quadratic"), rng=wind_rng,
                              noise=None, h_s=H_S, n_sub=N_SUB)
        self.sensors = SensorSuite(rng=sensor_rng, home=config.home, spec=config.sensors)
        self.sysid = VEHICLE_SYSID  # the flight controller's system; follows it (_set_sysid)
        self.gcs = GcsSide(self.plant, route=config.route, signing=signing)
        self.signing = self.gcs.signing
        self._fc_tx = Codec(sysid=VEHICLE_SYSID, compid=BRIDGE_COMPID)
        self._fc_rx = Codec(sysid=VEHICLE_SYSID, compid=BRIDGE_COMPID)
        self._garbage_before = 0
        self.stats = BridgeStats()
        self.phase = Phase.NO_FC
        self.steps = 0
        self.awaiting = False
        self.w_sq = np.zeros(4)  # rad²/s², our rotor order
        self.accel_enu_m_s2 = np.zeros(3)
        self.state_interval_usec = STATE_DEFAULT_INTERVAL_USEC
        self._conn_first_usec: int | None = None
        self._last_sensor_wall_s = 0.0
        self._silent_since_wall_s = 0.0  # the HIL_SENSOR the controller stopped answering at (wall s)
        self._silent_reported = False
        self._fc_handlers = {"HIL_ACTUATOR_CONTROLS": self._on_controls, "HEARTBEAT": self._on_fc_heartbeat,
                             "COMMAND_LONG": self._on_fc_command}

    # ------------------------------------------------------------------ state
    @property
    def time_usec(self) -> int:
        """Simulation time of the last HIL_SENSOR, µs (0 before the first)."""
        return self.steps * STEP_USEC

    @property
    def ready(self) -> bool:
        """True when ``step`` may run: free-run, or lockstep with the reply to the last HIL_SENSOR in."""
        return self.phase is Phase.FREE_RUN or (self.phase is Phase.LOCKSTEP and not self.awaiting)

    @property
    def garbage(self) -> int:
        """Frames and byte runs dropped as undecodable on the controller link, over every connection."""
        return self._garbage_before + self._fc_rx.stats.bad

    def fc_connected(self, peer: object) -> None:
        """A (new) flight controller is on the link: free-run until its first HIL_ACTUATOR_CONTROLS."""
        self.stats.connects += 1
        self.phase, self.awaiting, self._conn_first_usec = Phase.FREE_RUN, False, None
        self._garbage_before += self._fc_rx.stats.bad
        self._fc_rx = Codec(sysid=self.sysid, compid=BRIDGE_COMPID)
        self._silent_reported = False
        log.warning("flight controller connected (%s): free-running from time_usec=%d until its first "
                    "HIL_ACTUATOR_CONTROLS", peer, self.time_usec)

    def fc_disconnected(self) -> None:
        """The controller link is gone: the plant pauses until a controller connects."""
        if self.phase is not Phase.NO_FC:
            log.warning("flight controller disconnected at time_usec=%d: plant paused, waiting for a new "
                        "connection", self.time_usec)
        self.phase, self.awaiting = Phase.NO_FC, False

    # ------------------------------------------------------------------ time
    def step(self, wall_s: float) -> BridgeOutput:
        """One plant period of 4 ms with the held command; HIL_SENSOR and whatever else is due."""
        if not self.ready:
            raise HilError(f"step() while {self.phase.value} is waiting for HIL_ACTUATOR_CONTROLS")
        v0 = self.plant.x[6:9].copy()
        self.plant.step(self.w_sq)
        self.steps += 1
        self.accel_enu_m_s2 = (self.plant.x[6:9] - v0) / H_S  # mean acceleration over the step, ENU m/s²
        t = self.time_usec
        x = self.plant.x
        fc: list[MAVLinkMessage] = [hil_sensor(t, self.sensors.imu(x, self.accel_enu_m_s2, H_S))]
        if self.steps % GPS_EVERY == 0:
            g = self.sensors.gps(x)
            # HIL_GPS only from the receiver's first fix on (5 s, SensorSpec.gps_first_fix_s). Measured with PX4
            # v1.18β airframe 10016: a fix from t = 0 let EKF2 set its global origin (0.8 s) before its yaw had
            # aligned (2.7 s), "Preflight Fail: no heading reference" at every boot; HIL_GPS with fix_type 1 in
            # the first 5 s gave "Preflight: GPS fix too low" twice; silence until the fix, no warning at all.
            if g.fix_type >= 3:
                fc.append(hil_gps(self.config.utc_start_usec + t, g))
        iv = self.state_interval_usec
        if iv > 0 and t // iv > (t - STEP_USEC) // iv:  # phase-locked to simulation time
            fc.append(hil_state_quaternion(t, x, self.accel_enu_m_s2, self.plant.wind_m_s, self.config.home))
        gcs: list[MAVLinkMessage] = []
        if self.steps % WIND_EVERY == 0:  # the wind, and the ground truth for scoring true positions
            gcs.append(wind_cov(t, self.plant.wind_m_s, float(self.config.home[2]) + float(x[2])))
            gcs.append(hil_state_quaternion(t, x, self.accel_enu_m_s2, self.plant.wind_m_s, self.config.home))
        if v0[2] < -HARD_TOUCHDOWN_M_S and x[2] <= 0.0 and x[8] == 0.0:  # the ground stopped a fast descent
            self.stats.hard_touchdowns += 1
            log.warning("hit the ground at %.1f m/s (time_usec=%d): a crash for a real vehicle", -v0[2], t)
            gcs.extend(self.gcs.statustext(f"HIL: hit the ground at {-v0[2]:.1f} m/s", mav.MAV_SEVERITY_CRITICAL))
        if self._conn_first_usec is None:
            self._conn_first_usec = t
        self.awaiting = True
        self._last_sensor_wall_s = wall_s
        self.stats.sensors_sent += 1
        return BridgeOutput([self._fc_tx.encode(m) for m in fc], self.gcs.encode(gcs))

    def poll(self, wall_s: float) -> BridgeOutput:
        """Wall-clock timers: HEARTBEAT (1 Hz), parameter-list streaming, the signing report and counters, the
        silent-controller report."""
        gcs = self.gcs.poll(wall_s, self.time_usec // 1000)
        if self.phase is Phase.LOCKSTEP and self.awaiting and wall_s - self._last_sensor_wall_s >= SILENT_S:
            # A lost reply (bytes dropped on a serial link) would deadlock both sides, each waiting for the
            # other: nudge with one more HIL_SENSOR (4 ms of simulation) per SILENT_S of silence.
            self.awaiting = False
            self.stats.silences += 1
            if not self._silent_reported:
                self._silent_reported = True
                self._silent_since_wall_s = self._last_sensor_wall_s
                log.warning("flight controller silent: no HIL_ACTUATOR_CONTROLS for %.1f s since HIL_SENSOR "
                            "time_usec=%d; waiting, with one HIL_SENSOR per %.0f s (a new connection is accepted)",
                            wall_s - self._last_sensor_wall_s, self.time_usec, SILENT_S)
                gcs.extend(self.gcs.statustext("HIL: flight controller silent > 1 s", mav.MAV_SEVERITY_WARNING))
        return BridgeOutput([], self.gcs.encode(gcs))

    # ------------------------------------------------------------------ flight-controller link
    def receive_fc(self, data: bytes, wall_s: float) -> BridgeOutput:
        """Bytes from the flight controller (a stream: frames may span calls; garbage is counted)."""
        out = BridgeOutput()
        for frame in self._fc_rx.decode(data):
            handler = self._fc_handlers.get(frame.name)
            if handler is not None:
                out.extend(handler(frame, wall_s))
            elif self.config.route and not frame.name.startswith("HIL_"):
                out.to_gcs.append(frame.raw)
                self.stats.routed_to_gcs += 1
        return out

    def _on_controls(self, frame: Frame, wall_s: float) -> BridgeOutput:
        m = frame.msg
        self.stats.replies += 1
        if self.phase is Phase.NO_FC:
            return BridgeOutput()
        if self.phase is Phase.FREE_RUN:
            self.phase = Phase.LOCKSTEP
            log.warning("lockstep: first HIL_ACTUATOR_CONTROLS (time_usec=%d) at simulation time_usec=%d",
                        int(m.time_usec), self.time_usec)
        t = int(m.time_usec)
        first = self._conn_first_usec
        if first is not None and first <= t < self.time_usec:
            self.stats.stale_replies += 1
            return BridgeOutput()
        cmd = motor_command(list(m.controls), int(m.mode), self.airframe.omega_max)
        if cmd.refused:
            self.stats.refused_controls += 1
            self._warn(self.stats.refused_controls, "non-finite motor controls %s refused (rotors keep the "
                       "previous command)", [float(c) for c in m.controls[:4]])
        else:
            if cmd.clamped:
                self.stats.clamped_controls += 1
                self._warn(self.stats.clamped_controls, "motor controls %s outside [0, 1] clamped",
                           [float(c) for c in m.controls[:4]])
            self.w_sq = cmd.w_sq
        if not self.awaiting and not self._silent_reported:
            self.stats.extra_replies += 1
        self.awaiting = False
        if self._silent_reported:
            self._silent_reported = False
            log.warning("flight controller answering again after %.1f s", wall_s - self._silent_since_wall_s)
        return BridgeOutput()

    @staticmethod
    def _warn(count: int, fmt: str, *args: object) -> None:
        if count <= _WARN_FIRST or count % 1000 == 0:
            log.warning("HIL_ACTUATOR_CONTROLS #%d bad: " + fmt, count, *args)

    def _on_fc_heartbeat(self, frame: Frame, wall_s: float) -> BridgeOutput:
        m = frame.msg
        out = BridgeOutput()
        if self.config.route:
            out.to_gcs.append(frame.raw)
            self.stats.routed_to_gcs += 1
        if (m.autopilot != mav.MAV_AUTOPILOT_INVALID and m.type != mav.MAV_TYPE_GCS
                and frame.src_system != self.sysid):
            self._set_sysid(frame.src_system)
        return out

    def _set_sysid(self, sysid: int) -> None:
        log.warning("flight controller is system %d: the bridge now speaks as %d/%d", sysid, sysid, BRIDGE_COMPID)
        self.sysid = sysid
        self.gcs.set_sysid(sysid)  # the signing session (key, timestamps, streams) carries on
        self._fc_tx = Codec(sysid=sysid, compid=BRIDGE_COMPID)  # the controller link: never signed

    def _on_fc_command(self, frame: Frame, wall_s: float) -> BridgeOutput:
        m = frame.msg
        if m.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL and m.param1 == mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION:
            iv = float(m.param2)
            if math.isfinite(iv) and (iv in (-1.0, 0.0) or iv > 0.0):
                self.state_interval_usec = (STATE_DEFAULT_INTERVAL_USEC if iv == 0.0 else
                                            -1 if iv < 0.0 else max(STEP_USEC, int(iv)))
                result = mav.MAV_RESULT_ACCEPTED
                log.info("HIL_STATE_QUATERNION interval %d us", self.state_interval_usec)
            else:
                result = mav.MAV_RESULT_DENIED
        elif self.config.route:
            self.stats.routed_to_gcs += 1
            return BridgeOutput(to_gcs=[frame.raw])
        else:
            result = mav.MAV_RESULT_UNSUPPORTED
        ack = mav.MAVLink_command_ack_message(m.command, result, 0, 0, frame.src_system, frame.src_component)
        return BridgeOutput(to_fc=[self._fc_tx.encode(ack)])

    # ------------------------------------------------------------------ ground-station links
    @property
    def commands(self) -> CommandServer:
        """The ground-station side's command server."""
        return self.gcs.commands

    @property
    def params(self) -> ParamServer:
        """The ground-station side's parameters (``SIM_WIND_*``)."""
        return self.gcs.params

    def receive_gcs(self, data: bytes, wall_s: float, *, link: object = None, datagram: bool = True,
                    trusted: bool = False) -> BridgeOutput:
        """Bytes from a ground-station link (``link`` names it: a decoder and signing streams of its own;
        ``trusted``: it may set the key by SETUP_SIGNING). Only frames the signing policy accepts act or, in
        serial routing, reach the board; a SETUP_SIGNING never does (``gcs_side``)."""
        forward, msgs = self.gcs.receive(data, wall_s, link=link, datagram=datagram, trusted=trusted)
        self.stats.routed_to_fc += len(forward)
        return BridgeOutput(to_fc=forward, to_gcs=self.gcs.encode(msgs))
