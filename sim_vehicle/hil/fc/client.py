"""Our autopilot as a PX4-compatible HIL client, sans-IO: simulator bytes in, HIL_ACTUATOR_CONTROLS out.

``HilClient`` joins the one ``Vehicle`` (autopilot + MAVLink services) with a ``RemotePlant``:

* ``connected()``: what PX4 sends when it reaches a simulator: COMMAND_LONG SET_MESSAGE_INTERVAL (511) for
  HIL_STATE_QUATERNION (115) every 5000 µs, then one HEARTBEAT (quadrotor, autopilot PX4).
* ``receive_sim(data, wall_s)``: a chunk of the simulator's byte stream. HIL_SENSOR, HIL_GPS and
  HIL_STATE_QUATERNION feed the plant. Every HIL_SENSOR is answered by one control step (the control law
  at every HIL_SENSOR, period = the sensor's time step, 4 ms at PX4's 250 Hz) and one
  HIL_ACTUATOR_CONTROLS: ``time_usec`` echoed, ``mode`` 1 (+128 armed), ``flags`` 1 (lockstep),
  ``controls`` ω²/ω_max² per PX4 motor (1 FR, 2 RL, 3 FL, 4 RR; 0 when disarmed). A HIL_SENSOR with the
  same ``time_usec`` as the one before (jMAVSim free-running stamps whole milliseconds) gets the last command
  again, with no control step; only time going back is a restart. The step for a sensor runs
  once the rest of its chunk (the HIL_GPS / HIL_STATE_QUATERNION of the same simulator step) has been read,
  or when the next HIL_SENSOR arrives. With ``route`` (a board-style serial link, where the simulator routes
  ground-station traffic), every other message is served by the vehicle and the replies and telemetry also go
  back on the simulator link.

The vehicle's clock is the simulator's: ``t_s`` = HIL_SENSOR.time_usec. Output is a ``HilOutput`` of encoded
frames per side; ``sim_vehicle.hil.fc.runner`` does the I/O.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from link.codec import Codec, Frame
from link.dialect import MAVLinkMessage, mav
from link.profile import VEHICLE_COMPID, VEHICLE_SYSID
from sim_vehicle.hil.fc.remote_plant import RemotePlant
from sim_vehicle.hil.motors import MODE_FLAG_ARMED, PX4_TO_ROTOR
from sim_vehicle.vehicle.core import Vehicle

log = logging.getLogger(__name__)

STATE_INTERVAL_USEC = 5000  # what PX4 asks for
MODE_CUSTOM = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # 1
FLAG_LOCKSTEP = 1
_HIL = frozenset({"HIL_SENSOR", "HIL_GPS", "HIL_STATE_QUATERNION"})


@dataclass
class HilOutput:
    to_sim: list[bytes] = field(default_factory=list)
    to_gcs: list[bytes] = field(default_factory=list)


@dataclass
class ClientStats:
    replies: int = 0
    ignored: int = 0  # non-HIL messages from the simulator on a link that does not route
    time_jumps: int = 0
    repeats: int = 0  # HIL_SENSOR with the time of the one before (jMAVSim free-running, ms clock): last command again
    connects: int = 0


class HilClient:
    """The autopilot side of PX4's simulator API (see the module docstring)."""

    def __init__(self, vehicle: Vehicle, plant: RemotePlant, *, route: bool = False) -> None:
        if vehicle.plant is not plant:
            raise ValueError("the vehicle must fly this RemotePlant")
        self.vehicle, self.plant, self.route = vehicle, plant, route
        self.omega_max_sq = vehicle.airframe.omega_max**2
        self._rx = Codec(sysid=VEHICLE_SYSID, compid=VEHICLE_COMPID)
        self._tx = Codec(sysid=VEHICLE_SYSID, compid=VEHICLE_COMPID)
        self._garbage_before = 0
        self._pending: MAVLinkMessage | None = None
        self._last_usec: int | None = None
        self.state_ack: int | None = None  # MAV_RESULT of the simulator's answer to SET_MESSAGE_INTERVAL
        self.stats = ClientStats()
        self._controls = [0.0] * 16
        self._mode = MODE_CUSTOM
        self._report_wall_s: float | None = None  # a step whose telemetry is still to be reported
        self._truth_reported = False

    @property
    def garbage(self) -> int:
        """Undecodable frames / byte runs dropped on the simulator link, over every connection."""
        return self._garbage_before + self._rx.stats.bad

    # ------------------------------------------------------------------ connection
    def connected(self) -> list[bytes]:
        """A (new) simulator connection: fresh decoder; PX4's greeting."""
        self.stats.connects += 1
        self._garbage_before += self._rx.stats.bad
        self._rx = Codec(sysid=VEHICLE_SYSID, compid=VEHICLE_COMPID)
        self._pending = None
        msgs = [mav.MAVLink_command_long_message(0, 0, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                 mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, STATE_INTERVAL_USEC,
                                                 0, 0, 0, 0, 0),
                mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, 0, 3)]
        return [self._tx.encode(m) for m in msgs]

    # ------------------------------------------------------------------ simulator stream
    def receive_sim(self, data: bytes, wall_s: float, *, defer_report: bool = False) -> HilOutput:
        """Bytes of the simulator's stream: the HIL_ACTUATOR_CONTROLS that answer its HIL_SENSORs and the
        vehicle's telemetry of those steps. With ``defer_report`` the telemetry of the last step is left for
        ``report()``, so that the I/O layer can send the answer first (the simulator steps while we encode)."""
        out = HilOutput()
        for frame in self._rx.decode(data):
            name = frame.name
            if name == "HIL_SENSOR":
                if self._pending is not None:
                    self._answer(self._pending, wall_s, out)
                msg = frame.msg
                if int(getattr(msg, "id", 0)) != 0:
                    continue  # only IMU 0 drives the clock (as PX4)
                if int(msg.time_usec) == self._last_usec:  # no time has passed: no step, the same command
                    self.stats.repeats += 1
                    out.to_sim.append(self._controls_frame(int(msg.time_usec)))
                    continue
                self._check_time(int(msg.time_usec))
                self.plant.on_sensor(msg)
                self._pending = msg
            elif name == "HIL_STATE_QUATERNION":
                self.plant.on_state(frame.msg)
            elif name == "HIL_GPS":
                self.plant.on_gps(frame.msg)
            elif name == "COMMAND_ACK" and frame.msg.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL \
                    and frame.src_component != VEHICLE_COMPID and self.state_ack is None:
                self.state_ack = int(frame.msg.result)
                log.info("simulator answered SET_MESSAGE_INTERVAL(HIL_STATE_QUATERNION): result %d", self.state_ack)
            elif self.route and not name.startswith("HIL_"):
                self._serve(frame, wall_s, out)
            else:
                self.stats.ignored += 1
        if self._pending is not None:
            self._answer(self._pending, wall_s, out)
        if not defer_report:
            self._report(out)
        return out

    def report(self) -> HilOutput:
        """The telemetry of the last step answered with ``defer_report`` (empty if none is left)."""
        out = HilOutput()
        self._report(out)
        return out

    def _report(self, out: HilOutput) -> None:
        wall_s = self._report_wall_s
        if wall_s is None:
            return
        self._report_wall_s = None
        frames = self.vehicle.report(wall_s)
        out.to_gcs.extend(frames)
        if self.route:
            out.to_sim.extend(frames)

    def _check_time(self, t_usec: int) -> None:
        last = self._last_usec
        if last is not None and t_usec <= last:
            self.stats.time_jumps += 1
            log.warning("simulator time went back from time_usec=%d to %d (a new simulator?): the autopilot's "
                        "clock follows", last, t_usec)
            self.plant.time_usec = None
            self.vehicle.telemetry.restart(t_usec * 1e-6)
            ap = self.vehicle.autopilot
            # A new world: the vehicle it flew is gone (a new one rests at home). Flying on would take off
            # again by itself from a set-point in the air; disarm and say so, loud, to the ground station.
            ap.say("Simulator restarted: clock went back", mav.MAV_SEVERITY_CRITICAL)
            if ap.armed:
                log.warning("disarming: the simulator restarted while armed")
                ap._disarm()
        self._last_usec = t_usec

    def _serve(self, frame: Frame, wall_s: float, out: HilOutput) -> None:
        """A ground station's message routed by the simulator (serial HITL): answer on both sides. With a key,
        only what the signing policy accepts acts, and a routed SETUP_SIGNING is never trusted: it comes from the
        network side (``Vehicle.receive_routed``)."""
        v = self.vehicle
        try:
            msgs = v.receive_routed(frame, wall_s, link="sim")
        except Exception:  # as Vehicle.receive: a bug must not take the autopilot down
            log.exception("error while handling %s", frame.name)
            return
        enc = [v.codec.encode(m) for m in msgs]
        out.to_sim.extend(enc)
        out.to_gcs.extend(enc)

    def _answer(self, sensor: MAVLinkMessage, wall_s: float, out: HilOutput) -> None:
        """One control step for ``sensor`` and its HIL_ACTUATOR_CONTROLS (the step before reports first)."""
        self._pending = None
        self._report(out)
        plant, v = self.plant, self.vehicle
        plant.update()
        c = self._controls
        armed = False
        if plant.truth_rejected is not None and not self._truth_reported:
            self._truth_reported = True
            flying = "flying on our estimator" if plant.source == "auto" else "flying on it anyway (--state truth)"
            log.warning("%s: %s", plant.truth_rejected, flying)
            v.autopilot.say("Sim truth disagrees with sensors: " + ("estimator" if plant.source == "auto" else "used"),
                            mav.MAV_SEVERITY_NOTICE)
        if plant.using != "none":
            if plant.rehomed is not None and v.autopilot.home != plant.rehomed:
                log.warning("home is now %.7f, %.7f, %.1f m (from the simulator's first fix)", *plant.rehomed)
                v.autopilot.home = plant.rehomed
            v.control(wall_s)
            self._report_wall_s = wall_s
            armed = v.autopilot.armed
        if armed:
            w, s = plant.command, 1.0 / self.omega_max_sq
            for i in range(4):
                c[i] = float(w[PX4_TO_ROTOR[i]]) * s
        else:
            c[0] = c[1] = c[2] = c[3] = 0.0
        self._mode = MODE_CUSTOM | (MODE_FLAG_ARMED if armed else 0)
        out.to_sim.append(self._controls_frame(int(sensor.time_usec)))

    def _controls_frame(self, time_usec: int) -> bytes:
        """HIL_ACTUATOR_CONTROLS of the last step, answering the sensor of ``time_usec``."""
        self.stats.replies += 1
        return self._tx.encode(mav.MAVLink_hil_actuator_controls_message(time_usec, self._controls, self._mode,
                                                                         FLAG_LOCKSTEP))
