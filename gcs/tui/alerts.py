"""Alerts and readiness on the flight screen: STATUSTEXT of severity WARNING and worse in colour in the event
log, a Textual notification for CRITICAL and worse, and the one-line ready indicator under the signing banner.

* :class:`EventLog` — the event log (a Textual ``Log``, so every ``Log`` reader keeps working) whose lines
  ``[EMERG]``/``[ALERT]``/``[CRIT]`` (white on red), ``[ERROR]`` (red) and ``[WARN]`` (yellow) stand out: the
  vehicle's STATUSTEXT lines as ``gcs.tui.status.statustext_lines`` writes them. Our own lines never start with
  ``[``, and a vehicle's text cannot fake a level: the level is the line's first word, which we write.
* :func:`notify_alerts` — a notification per new STATUSTEXT of severity CRITICAL or worse (QGroundControl pops
  these up too), with the severity as its title.
* :func:`readiness` / :class:`ReadyIndicator` — pure text and level from the latest state and link health:
  link lost (the vehicle's HEARTBEAT silent, ``gcs.client.health``), a failsafe (HEARTBEAT ``system_status``
  CRITICAL or EMERGENCY, with the newest CRITICAL-or-worse text), armed, or on the ground whether the vehicle
  is ready to arm: SYS_STATUS's MAV_SYS_STATUS_PREARM_CHECK bit (healthy = checks pass) and the sensors that are
  present and enabled but not healthy, by name; a lossy link is added as a warning. The bit's two conventions:
  present and enabled, then healthy or not (the MAVLink spec; our vehicle); or only in ``health``, never present
  (PX4 v1.18: set while its checks pass, cleared while one fails). A vehicle whose health has shown the bit
  (``prearm_seen``) and whose present mask lacks it is read the PX4 way.

Everything here is redrawn by the flight screen's status timer, so a failsafe the vehicle announces is on
screen at the first redraw after its STATUSTEXT or HEARTBEAT arrived.
"""

from __future__ import annotations

import re
from typing import Any

from rich.highlighter import Highlighter
from rich.text import Text
from textual.app import App
from textual.widgets import Log

from gcs.client import LinkHealth, State, StatusText
from gcs.tui.level_line import LevelLine
from gcs.tui.status import SEVERITY, printable
from link.dialect import mav

#: STATUSTEXT at this severity or worse (lower) get a notification (EMERGENCY, ALERT, CRITICAL).
NOTIFY_AT = mav.MAV_SEVERITY_CRITICAL
#: s a notification stays up.
NOTIFY_TIMEOUT_S = 10.0
#: loss fraction from which the ready line warns about the link.
LOSSY_LINK = 0.05
#: MAV_STATE values that mean a failsafe or worse.
FAILSAFE_STATES = {mav.MAV_STATE_CRITICAL: "CRITICAL", mav.MAV_STATE_EMERGENCY: "EMERGENCY"}
PREARM = mav.MAV_SYS_STATUS_PREARM_CHECK
#: STATUSTEXTs looked back through for a ``Preflight Fail`` reason.
RECENT_TEXTS = 10

#: line styles by the level word the event log writes first.
LINE_STYLES = {"EMERG": "bold white on red", "ALERT": "bold white on red", "CRIT": "bold white on red",
               "ERROR": "bold red", "WARN": "bold yellow"}
_LEVEL = re.compile(r"^\[(EMERG|ALERT|CRIT|ERROR|WARN)\] ")

#: shorter names for MAV_SYS_STATUS_SENSOR bits (the rest: the enum name without its prefix).
_SHORT = {"3D_GYRO": "GYRO", "3D_ACCEL": "ACCEL", "3D_MAG": "MAG", "ABSOLUTE_PRESSURE": "BARO",
          "DIFFERENTIAL_PRESSURE": "AIRSPEED", "3D_GYRO2": "GYRO2", "3D_ACCEL2": "ACCEL2", "3D_MAG2": "MAG2",
          "ANGULAR_RATE_CONTROL": "RATE_CTL", "ATTITUDE_STABILIZATION": "ATT_CTL", "YAW_POSITION": "YAW_CTL",
          "Z_ALTITUDE_CONTROL": "ALT_CTL", "XY_POSITION_CONTROL": "POS_CTL", "MOTOR_OUTPUTS": "MOTORS",
          "RC_RECEIVER": "RC", "EXTERNAL_GROUND_TRUTH": "GND_TRUTH", "VISION_POSITION": "VISION",
          "LASER_POSITION": "LASER", "OPTICAL_FLOW": "FLOW", "OBSTACLE_AVOIDANCE": "AVOIDANCE"}


class SeverityHighlighter(Highlighter):
    """Colours a whole event-log line by its leading ``[LEVEL]`` (WARN and worse); other lines as they are."""

    def highlight(self, text: Text) -> None:
        m = _LEVEL.match(text.plain)
        if m is not None:
            text.stylize(LINE_STYLES[m[1]])


class EventLog(Log):
    """The flight screen's event log: a ``Log`` with :class:`SeverityHighlighter`."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(highlight=True, **kwargs)  # type: ignore[arg-type]
        self.highlighter = SeverityHighlighter()


def severity_name(severity: int) -> str:
    return SEVERITY[severity] if 0 <= severity < len(SEVERITY) else str(severity)


def notify_alerts(app: App[object], new: list[StatusText]) -> int:
    """A notification for each of ``new`` at CRITICAL or worse; how many were posted."""
    posted = 0
    for st in new:
        if 0 <= st.severity <= NOTIFY_AT:
            app.notify(printable(st.text.rstrip("\t")), title=f"Vehicle {severity_name(st.severity)}",
                       severity="error", timeout=NOTIFY_TIMEOUT_S)
            posted += 1
    return posted


def sensor_name(bit: int) -> str:
    entry = mav.enums["MAV_SYS_STATUS_SENSOR"].get(bit)
    if entry is None:
        return f"0x{bit:x}"
    name = str(entry.name).removeprefix("MAV_SYS_STATUS_").removeprefix("SENSOR_")
    return _SHORT.get(name, name)


def failing_sensors(sensors: tuple[int, int, int] | None) -> list[str]:
    """Names of the sensors present and enabled but not healthy (the pre-arm bit aside), lowest bit first."""
    if sensors is None:
        return []
    present, enabled, health = sensors
    bad = present & enabled & ~health & ~PREARM & 0x7FFFFFFF  # bit 31: "extension used", not a sensor
    return [sensor_name(1 << i) for i in range(31) if bad >> i & 1]


def _last_alert(state: State, worst: int, prefer: str = "") -> str | None:
    """The newest STATUSTEXT at ``worst`` or worse; with ``prefer``, the newest of the last RECENT_TEXTS that
    starts with it first (PX4 says why in ``Preflight Fail: …`` and then only ``Arming denied: Resolve system
    health failures first``)."""
    alerts = [st for st in state.statustext if 0 <= st.severity <= worst]
    if prefer:
        for st in reversed(state.statustext[-RECENT_TEXTS:]):
            if st in alerts and st.text.startswith(prefer):
                return printable(st.text.rstrip("\t"))
    return printable(alerts[-1].text.rstrip("\t")) if alerts else None


def prearm_reported(state: State | None) -> bool:
    """Whether SYS_STATUS's health shows the pre-arm bit now (PX4 reports it there alone)."""
    return state is not None and state.sensors is not None and bool(state.sensors[2] & PREARM)


def readiness(state: State | None, link: LinkHealth | None, prearm_seen: bool = False) -> tuple[str, str]:
    """(the ready line, its level: ``-ok``, ``-warn``, ``-bad``, ``-unknown``) of the latest state;
    ``prearm_seen``: the vehicle's health has shown the pre-arm bit before (:func:`prearm_reported`)."""
    if state is None or link is None:
        return "Ready --  not connected", "-unknown"
    if link.lost:
        hb = "" if link.since_heartbeat_s is None else f" for {link.since_heartbeat_s:.1f} s"
        return f"LINK LOST  no heartbeat from the vehicle{hb}", "-bad"
    sick = failing_sensors(state.sensors)
    unhealthy = f"  unhealthy: {', '.join(sick)}" if sick else ""
    lossy = (f"  link loss {100 * link.loss_fraction:.0f} %" if link.loss_fraction >= LOSSY_LINK else "")
    if state.system_status in FAILSAFE_STATES:
        why = _last_alert(state, mav.MAV_SEVERITY_CRITICAL)
        text = f"FAILSAFE  vehicle {FAILSAFE_STATES[state.system_status]}" + (f": {why}" if why else "")
        return text + unhealthy + lossy, "-bad"
    if state.armed:
        return f"ARMED{unhealthy}{lossy}", "-bad" if sick else "-warn" if lossy else "-ok"
    if state.sensors is None:
        return f"Ready --  no SYS_STATUS yet{lossy}", "-unknown"
    present, enabled, health = state.sensors
    health_only = not present & PREARM and (prearm_seen or health & PREARM)  # PX4's way
    if not present & enabled & PREARM and not health_only:
        return f"Ready ?  the vehicle reports no pre-arm check{unhealthy}{lossy}", "-bad" if sick else "-unknown"
    if not health & PREARM:
        why = _last_alert(state, mav.MAV_SEVERITY_WARNING, prefer="Preflight Fail")
        return f"NOT READY  pre-arm checks fail{unhealthy}" + (f"  last: {why}" if why else "") + lossy, "-bad"
    if sick:
        return f"NOT READY{unhealthy}{lossy}", "-bad"
    return f"READY to arm{lossy}", "-warn" if lossy else "-ok"


class ReadyIndicator(LevelLine):
    """One line under the signing banner: :func:`readiness`, coloured by level; redrawn only when it changes."""

    LEVELS = ("-ok", "-warn", "-bad", "-unknown")
    DEFAULT_CSS = """
    ReadyIndicator {
        height: 1;
        padding: 0 1;
        text-wrap: nowrap;
        text-overflow: ellipsis;
    }
    ReadyIndicator.-ok { background: $success 40%; }
    ReadyIndicator.-warn { background: $warning 50%; }
    ReadyIndicator.-bad { background: $error; color: $text; text-style: bold; }
    ReadyIndicator.-unknown { background: $panel; }
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(*readiness(None, None), **kwargs)
        self._prearm_seen = False

    def show(self, state: State | None, link: LinkHealth | None) -> None:
        self._prearm_seen = (self._prearm_seen or prearm_reported(state)) and state is not None
        self.set_line(*readiness(state, link, self._prearm_seen))
