"""The HIL bridge's own MAVLink component toward ground stations (compid 25), sans-IO: identity, signing, its
services (the gust command, ``SIM_WIND_*``, their metadata: COMPONENT_METADATA and its files over MAVFTP), and
what serial routing lets through to the board.

Signing (docs/security.md): with a key (``--signing-key``/``--signing-passphrase``, or one set by SETUP_SIGNING over
a trusted link and kept in the bridge's own state file) everything the bridge sends to ground stations is signed,
and a frame from a ground station that the policy refuses (unsigned, another key, replayed, stale, future) is
dropped whole: no gust, no PARAM_SET, no FTP request, and in serial routing (HITL) it is not forwarded to the board
either. A SETUP_SIGNING is never forwarded to the board, key or none: the serial port is the board's USB link, and
an unkeyed PX4 v1.18 takes the first SETUP_SIGNING on any link, unsigned (docs/px4-sitl.md "Signing"), so one
forwarded from UDP would let a network peer key the board.
One addressed to the bridge (target component 25 or 0) sets the bridge's key when it came over a trusted link.
The controller link (PX4's simulator API on TCP 4560, or the serial port's HIL traffic) is never signed and never
checked (``sim_vehicle.hil.simulator.bridge``).
"""

from __future__ import annotations

import logging
import math
import time

from link.codec import Codec, Frame
from link.command import CommandRequest, CommandServer
from link.dialect import MAVLinkMessage, mav
from link.ftp import FtpResponder
from link.metadata_server import MetadataServer
from link.params import ParamChanged, ParamServer
from link.profile import BRIDGE_COMPID, MAV_CMD_GUST, VEHICLE_SYSID
from link.service import addressed_to_us
from link.signing_session import SigningSession
from link.statustext import StatusTextIds, statustext_messages
from sim_vehicle.physics.plant import PlantSim
from sim_vehicle.signing import SigningCounters
from sim_vehicle.vehicle.wind_control import apply_gust_command, apply_wind_param, wind_param_specs

log = logging.getLogger(__name__)

HEARTBEAT_S = 1.0  # wall s between the bridge's HEARTBEATs


class GcsSide:
    """The bridge's ground-station component (see the module docstring). ``route``: serial HITL routing."""

    def __init__(self, plant: PlantSim, *, route: bool, signing: SigningSession | None = None) -> None:
        self.plant = plant
        self.route = route
        self.sysid = VEHICLE_SYSID
        self.signing = signing if signing is not None else SigningSession(clock=time.time)
        self.codec = Codec(sysid=VEHICLE_SYSID, compid=BRIDGE_COMPID, signing=self.signing)
        self._rx: dict[object, Codec] = {}
        self.commands = CommandServer(sysid=VEHICLE_SYSID, compid=BRIDGE_COMPID)
        self.params = ParamServer(wind_param_specs(), sysid=VEHICLE_SYSID, compid=BRIDGE_COMPID)
        self.metadata = MetadataServer(wind_param_specs())  # COMPONENT_METADATA and its files over FTP
        # everything else NAKed at once: MAVProxy falls back to PARAM_REQUEST_LIST
        self.ftp = FtpResponder(sysid=VEHICLE_SYSID, compid=BRIDGE_COMPID, files=self.metadata.files)
        self._counters = SigningCounters(self.signing)
        self._text_ids = StatusTextIds()
        self._next_heartbeat_s = -math.inf
        self.routed_to_fc = 0
        self.accepted_last = 0  # frames the last receive() accepted
        self.setup_refused = 0  # SETUP_SIGNING frames kept from the board (serial routing)

    def set_sysid(self, sysid: int) -> None:
        """Speak as ``sysid`` (the flight controller's); the signing session, its key and streams carry on."""
        self.sysid = sysid
        self.codec = Codec(sysid=sysid, compid=BRIDGE_COMPID, signing=self.signing)
        self.commands.sysid = self.params.sysid = self.ftp.sysid = sysid

    def statustext(self, text: str, severity: int) -> list[MAVLinkMessage]:
        """``text`` as STATUSTEXT: one message, or MAVLink 2 chunks when longer than 50 characters."""
        return statustext_messages(severity, text, self._text_ids.next())

    def encode(self, msgs: list[MAVLinkMessage]) -> list[bytes]:
        return [self.codec.encode(m) for m in msgs]

    def poll(self, wall_s: float, time_boot_ms: int) -> list[MAVLinkMessage]:
        """HEARTBEAT (1 Hz), parameter-list streaming, the signing report (STATUSTEXT, at most every 10 s) and
        counters (NAMED_VALUE_INT SIGN_*, as the vehicle's)."""
        msgs: list[MAVLinkMessage] = []
        if wall_s >= self._next_heartbeat_s:
            self._next_heartbeat_s = wall_s + HEARTBEAT_S
            msgs.append(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GENERIC, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                                                      mav.MAV_STATE_ACTIVE, 3))
        msgs.extend(self.params.poll(wall_s).messages)
        if self.signing.active:
            text = self.signing.report_due(wall_s)
            if text is not None:
                log.warning("%s", text)
                msgs.extend(self.statustext(text, mav.MAV_SEVERITY_WARNING))
        msgs.extend(self._counters.due(wall_s, time_boot_ms))
        return msgs

    # ------------------------------------------------------------------ input
    def receive(self, data: bytes, wall_s: float, *, link: object = None, datagram: bool = True,
                trusted: bool = False) -> tuple[list[bytes], list[MAVLinkMessage]]:
        """Bytes from a ground-station link: (raw frames to forward to the board, our replies). ``trusted``: the
        link may set our key by SETUP_SIGNING (``sim_vehicle.signing.TrustedLinks``)."""
        rx = self._rx.get(link)
        if rx is None:
            rx = self._rx[link] = Codec(sysid=VEHICLE_SYSID, compid=BRIDGE_COMPID, signing=self.signing)
        frames = rx.decode_datagram(data, link) if datagram else rx.decode(data, link)
        if trusted:  # a key rotation over a trusted link: signed with the old key, or by a station without it
            for f, verdict in rx.rejected_frames:
                if f.name == "SETUP_SIGNING":
                    self.signing.accept_anyway(verdict, link)
                    rx.stats.rejected -= 1
                    frames.append(f)
        self.accepted_last = len(frames)  # the runner learns a udpin peer only from an accepted frame
        forward: list[bytes] = []
        msgs: list[MAVLinkMessage] = []
        for frame in frames:
            name = frame.name
            if name == "SETUP_SIGNING":
                msgs.extend(self._setup_signing(frame, trusted))
                continue  # never to the board
            if self.route and not name.startswith("HIL_") and not self._only_ours(frame):
                forward.append(frame.raw)
                self.routed_to_fc += 1
            if name in ("COMMAND_LONG", "COMMAND_INT"):
                res = self.commands.handle(frame, wall_s)
                msgs.extend(res.messages)
                for ev in res.events:
                    if isinstance(ev, CommandRequest):
                        msgs.extend(self._command(ev, wall_s))
            elif name.startswith("PARAM_"):
                res = self.params.handle(frame, wall_s)
                msgs.extend(res.messages)
                for ev in res.events:
                    if isinstance(ev, ParamChanged):
                        apply_wind_param(self.plant, ev.name, self.params.get)
            elif name == "FILE_TRANSFER_PROTOCOL":
                msgs.extend(self.ftp.handle(frame, wall_s).messages)
        return forward, msgs

    def _only_ours(self, frame: Frame) -> bool:
        m = frame.msg
        tc = getattr(m, "target_component", None)
        return tc == BRIDGE_COMPID and getattr(m, "target_system", None) in (0, self.sysid)

    def _setup_signing(self, frame: Frame, trusted: bool) -> list[MAVLinkMessage]:
        m = frame.msg
        if self.route:
            self.setup_refused += 1
        if not addressed_to_us(m.target_system, m.target_component, self.sysid, BRIDGE_COMPID):
            log.warning("SETUP_SIGNING from %d/%d for %d/%d not forwarded to the flight controller (set the "
                        "board's key over its own USB link)", frame.src_system, frame.src_component,
                        m.target_system, m.target_component)
            return []
        res = self.signing.setup(bytes(m.secret_key), int(m.initial_timestamp), trusted=trusted)
        log.warning("%s (from %d/%d)", res.text, frame.src_system, frame.src_component)
        return self.statustext(f"HIL bridge: {res.text}",
                               mav.MAV_SEVERITY_NOTICE if res.accepted else mav.MAV_SEVERITY_WARNING)

    def _command(self, req: CommandRequest, wall_s: float) -> list[MAVLinkMessage]:
        extra: list[MAVLinkMessage] = []
        meta = (self.metadata.answer(int(req.params[0]), int(self.plant.t_s * 1000))
                if req.command == mav.MAV_CMD_REQUEST_MESSAGE and math.isfinite(req.params[0]) else None)
        if meta is not None:
            result, extra = mav.MAV_RESULT_ACCEPTED, meta
        elif req.command != MAV_CMD_GUST:
            result = mav.MAV_RESULT_UNSUPPORTED
        elif any(math.isinf(v) for v in req.params):
            result = mav.MAV_RESULT_DENIED
        else:
            res = apply_gust_command(self.plant, req.params)
            log.info("%s", res.text)
            extra.extend(self.statustext(res.text, mav.MAV_SEVERITY_WARNING if res.warning else
                                         mav.MAV_SEVERITY_INFO))
            result = mav.MAV_RESULT_ACCEPTED if res.accepted else mav.MAV_RESULT_DENIED
        return self.commands.ack(req, result, wall_s).messages + extra
