"""Geofence enforcement and rally points, as PX4's navigator and commander do them (``navigator/geofence.cpp``,
``navigator_main.cpp`` ``geofence_breach_check``, ``commander/failsafe/failsafe.cpp`` ``fromGfActParam``).

* The fence is the stored MISSION_TYPE_FENCE items, active as soon as an upload is stored (PX4 reloads its
  fence when the upload's id changes). Each region that does not contain home is discarded ("Geofence
  invalid, doesn't contain Home position"), and, while flying with GF_ACTION != 0, each that does not contain
  the vehicle ("Geofence invalid, doesn't contain current vehicle position"): stored, not enforced.
* GF_MAX_HOR_DIST / GF_MAX_VER_DIST (m, 0 = off): a cylinder around home, with or without a stored fence.
* Every ``CHECK_S`` of simulation time the measured position is checked; a breach is announced (CRITICAL,
  PX4's texts) and GF_ACTION taken once when it begins while armed: 1 warning only, 2 hold (loiter where
  it is), 3 return, 4 terminate (motors off), 5 land. Hold and return are not taken during a landing or a
  return, land not during a landing. It clears once the vehicle has been back inside for ``CLEAR_S``; the next
  breach acts again.
* RTL flies to the closest of home and the rally points (PX4's default RTL_TYPE 0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from link.dialect import mav
from link.frames import geodetic_to_enu
from link.mission import FENCE, RALLY, MissionCleared, MissionItem, MissionUploaded, MissionUploadFailed
from link.mission.fence import FenceError, LocalRegion, allowed, parse_fence, parse_rally, to_local
from link.mission.fence import check_items as plan_check
from sim_vehicle.autopilot.modes import Mode

if TYPE_CHECKING:
    from sim_vehicle.autopilot.autopilot import Autopilot

#: s of simulation time between two checks (PX4's GEOFENCE_CHECK_INTERVAL_US, 200 ms).
CHECK_S = 0.2
#: s back inside before a breach counts as over: position noise at the boundary is not a new breach each time
#: (PX4 latches the breach while it loiters after one; this holds for every action).
CLEAR_S = 1.0
__all__ = ["Geofence", "apply_plan_event", "plan_check"]
GF_NONE, GF_WARN, GF_HOLD, GF_RTL, GF_TERMINATE, GF_LAND = range(6)
#: What each GF_ACTION does, as PX4's failsafe announces it ("Failsafe activated: switching to {action}").
ACTION_NAMES = {GF_HOLD: "Hold", GF_RTL: "RTL", GF_TERMINATE: "Terminate", GF_LAND: "Land"}
TEXT_FENCE = "Geofence: approaching or outside geofence"
TEXT_MAX_DIST = "Geofence: exceeding maximum distance to Home"
TEXT_MAX_ALT = "Geofence: exceeding maximum altitude above Home"


class Geofence:
    """The fence and rally points the autopilot enforces and returns to (the module docstring)."""

    def __init__(self) -> None:
        self.items: tuple[MissionItem, ...] = ()  # the stored fence items
        self.regions: list[LocalRegion] = []  # the enforced regions, ENU m around home
        self.rally_en_m: list[tuple[float, float]] = []
        self.breached = False  # the last check found a violation
        self.reasons: list[str] = []  # what it found
        self._acted_mode: Mode | None = None  # the mode this breach's action switched to
        self._next_check_s = 0.0
        self._inside_since_s: float | None = None  # during a breach: since when the checks find it inside

    # ------------------------------------------------------------------ plans (stored uploads)
    def set_fence(self, ap: Autopilot, items: Sequence[MissionItem]) -> None:
        """A stored fence upload (empty: cleared). Items the server stored are valid (``check_items``)."""
        self.items = tuple(items)
        self.regions = []
        try:
            regions = parse_fence(items)
        except FenceError as exc:  # not reached through the server, which refuses these; kept as a guard
            ap.say(f"Geofence refused: {exc}"[:100], mav.MAV_SEVERITY_CRITICAL)
            return
        flying = ap.armed and ap.in_air and self.action(ap) != GF_NONE
        e, n = float(ap.pos[0]), float(ap.pos[1])
        for region in regions:
            local = to_local(region, ap.home)
            if not local.allows(0.0, 0.0):
                ap.say("Geofence invalid, doesn't contain Home position", mav.MAV_SEVERITY_CRITICAL)
            elif flying and not local.allows(e, n):
                ap.say("Geofence invalid, doesn't contain current vehicle position", mav.MAV_SEVERITY_CRITICAL)
            else:
                self.regions.append(local)
        self._next_check_s = ap.t_s  # checked again at the next period

    def set_rally(self, ap: Autopilot, items: Sequence[MissionItem]) -> None:
        """A stored rally upload (empty: cleared)."""
        try:
            points = parse_rally(items)
        except FenceError as exc:
            ap.say(f"Rally points refused: {exc}"[:100], mav.MAV_SEVERITY_CRITICAL)
            points = []
        self.rally_en_m = []
        for p in points:
            v = geodetic_to_enu(p.lat_deg, p.lon_deg, ap.home[2], ap.home)
            self.rally_en_m.append((float(v[0]), float(v[1])))

    # ------------------------------------------------------------------ state
    @staticmethod
    def action(ap: Autopilot) -> int:
        value = ap.param("GF_ACTION")
        return int(value) if math.isfinite(value) and GF_NONE <= value <= GF_LAND else GF_WARN

    def _limits(self, ap: Autopilot) -> tuple[float, float]:
        return ap.param("GF_MAX_HOR_DIST"), ap.param("GF_MAX_VER_DIST")

    def present(self, ap: Autopilot) -> bool:
        """A fence is stored or a maximum distance set (SYS_STATUS GEOFENCE present)."""
        hor, ver = self._limits(ap)
        return bool(self.items) or hor > 0.0 or ver > 0.0

    def enabled(self, ap: Autopilot) -> bool:
        """Something is enforced and GF_ACTION is not 0 (SYS_STATUS GEOFENCE enabled)."""
        hor, ver = self._limits(ap)
        return self.action(ap) != GF_NONE and (bool(self.regions) or hor > 0.0 or ver > 0.0)

    def active(self, ap: Autopilot) -> bool:
        """This breach's action holds control: until the vehicle is back inside, another mode is chosen or it
        disarms (PX4's ClearCondition OnModeChangeOrDisarm); HEARTBEAT then says MAV_STATE_CRITICAL."""
        return self.breached and ap.armed and self._acted_mode is not None and ap.mode == self._acted_mode

    def violations(self, ap: Autopilot) -> list[str]:
        """What the position violates now (PX4's texts), empty when inside."""
        e, n, u = float(ap.pos[0]), float(ap.pos[1]), float(ap.pos[2])
        if not (math.isfinite(e) and math.isfinite(n) and math.isfinite(u)):
            return []  # no valid position: PX4 does not check either
        out = []
        hor, ver = self._limits(ap)
        if hor > 0.0 and math.hypot(e, n) >= hor:
            out.append(TEXT_MAX_DIST)
        if ver > 0.0 and u >= ver:
            out.append(TEXT_MAX_ALT)
        if not allowed(self.regions, e, n):
            out.append(TEXT_FENCE)
        return out

    # ------------------------------------------------------------------ the check, once per period
    def step(self, ap: Autopilot) -> None:
        if ap.t_s + 1e-9 < self._next_check_s:
            return
        self._next_check_s = ap.t_s + CHECK_S
        action = self.action(ap)
        reasons = self.violations(ap) if action != GF_NONE else []
        was = self.breached
        if not reasons and was and action != GF_NONE:  # inside again: over once inside for CLEAR_S
            if self._inside_since_s is None:
                self._inside_since_s = ap.t_s
            if ap.t_s - self._inside_since_s < CLEAR_S - 1e-9:
                return
        self._inside_since_s = None
        self.reasons, self.breached = reasons, bool(reasons)
        if not self.breached:
            self._acted_mode = None
            return
        if was or not ap.armed:
            return
        for text in self.reasons:
            ap.say(text, mav.MAV_SEVERITY_CRITICAL)
        self._act(ap, action)

    def _act(self, ap: Autopilot, action: int) -> None:
        mode = ap.mode
        if action == GF_WARN or not ap.in_air:
            return
        if action in (GF_HOLD, GF_RTL) and mode in (Mode.LAND, Mode.RTL):
            return
        if action == GF_LAND and mode == Mode.LAND:
            return
        ap.say(f"Failsafe activated: switching to {ACTION_NAMES[action]}", mav.MAV_SEVERITY_CRITICAL)
        if action == GF_TERMINATE:
            ap.arm(False, force=True)
            return
        self._acted_mode = {GF_HOLD: Mode.LOITER, GF_RTL: Mode.RTL, GF_LAND: Mode.LAND}[action]
        ap.enter(self._acted_mode)

    # ------------------------------------------------------------------ return
    def rtl_destination(self, e_m: float, n_m: float) -> tuple[float, float]:
        """The closest of home (0, 0) and the rally points to (e, n), ENU m."""
        return min([(0.0, 0.0), *self.rally_en_m], key=lambda p: math.hypot(p[0] - e_m, p[1] - n_m))


def apply_plan_event(ap: Autopilot, ev: object) -> None:
    """A mission-server event for the fence or the rally points: stored, cleared, or refused (said)."""
    if isinstance(ev, MissionUploaded) and ev.mission_type in (FENCE, RALLY):
        (ap.geofence.set_fence if ev.mission_type == FENCE else ap.geofence.set_rally)(ap, ev.items)
    elif isinstance(ev, MissionCleared) and ev.mission_type in (FENCE, RALLY):
        (ap.geofence.set_fence if ev.mission_type == FENCE else ap.geofence.set_rally)(ap, ())
    elif isinstance(ev, MissionUploadFailed) and ev.mission_type in (FENCE, RALLY) and ev.refused:
        what = "Geofence" if ev.mission_type == FENCE else "Rally points"
        ap.say(f"{what} refused: {ev.reason}", mav.MAV_SEVERITY_WARNING)
