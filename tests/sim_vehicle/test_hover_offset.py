"""Regression: a second goto to the same point, sent after the vehicle landed, re-armed and took off again,
must be flown, not swallowed as a "retry" of the first one (COMMAND_INT has no confirmation field, and the
command server's 3-s dedupe window is wall time: at --speed 10 a whole short flight fits inside it).

Symptom it guards against (gcs experiment --connect, second law): the vehicle hovered at its takeoff point,
4-9 cm from the objective, with every controller state at rest around that (wrong) set-point.
"""

from __future__ import annotations

import math

import numpy as np

from link.codec import Codec
from link.command import CommandServer
from link.dialect import mav
from link.frames import DEFAULT_HOME, enu_to_geodetic
from sim_vehicle.autopilot.modes import LANDED_IN_AIR
from sim_vehicle.vehicle.core import Vehicle, VehicleConfig

GCS = Codec(sysid=255, compid=190)
SPEED = 10.0  # wall s = vehicle s / SPEED, as sim-vehicle --speed 10


def _goto_msg(e: float, n: float, u: float):
    lat, lon, _ = enu_to_geodetic([e, n, 0.0], DEFAULT_HOME)
    return mav.MAVLink_command_int_message(1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_DO_REPOSITION,
                                           0, 0, -1.0, mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0.0, math.nan,
                                           round(lat * 1e7), round(lon * 1e7), float(u))


def _frame(msg):
    (f,) = Codec(sysid=1, compid=1).decode_datagram(GCS.encode(msg))
    return f


def test_identical_command_int_after_another_command_is_new() -> None:
    server = CommandServer(sysid=1, compid=1)
    goto = _goto_msg(1.0, 1.0, 1.0)
    (req,) = server.handle(_frame(goto), 0.0).events
    server.ack(req, mav.MAV_RESULT_ACCEPTED, 0.0)
    assert not server.handle(_frame(goto), 0.2).events  # a real retry (no other command between): deduped
    land = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_NAV_LAND, 0, *([math.nan] * 7))
    (lreq,) = server.handle(_frame(land), 0.5).events
    server.ack(lreq, mav.MAV_RESULT_ACCEPTED, 0.5)
    assert len(server.handle(_frame(goto), 1.5).events) == 1  # after another command: a new goto


def test_second_flight_to_the_same_objective_reaches_it() -> None:
    v = Vehicle(VehicleConfig(law="astrl", seed=3))
    ap = v.autopilot

    def send(msg) -> None:
        v.receive(GCS.encode(msg), v.t_s / SPEED)

    def long(cmd: int, *p: float) -> None:
        send(mav.MAVLink_command_long_message(1, 1, cmd, 0, *(list(p) + [math.nan] * (7 - len(p)))))

    def run(seconds: float, until=None) -> None:
        t0 = v.t_s
        while v.t_s - t0 < seconds and not (until and until()):
            v.tick(v.t_s / SPEED)

    def fly_to_objective(hover_s: float) -> np.ndarray:
        long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        long(mav.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 6), DEFAULT_HOME[2] + 1.0)
        run(30.0, lambda: ap.landed_state == LANDED_IN_AIR)
        send(_goto_msg(1.0, 1.0, 1.0))
        run(5.0)
        xs = []
        for _ in range(int(hover_s / v.plant.h_s)):
            v.tick(v.t_s / SPEED)
            xs.append(v.plant.x[:3].copy())
        return np.mean(xs, axis=0)

    first = fly_to_objective(3.0)
    long(mav.MAV_CMD_USER_1, 3.0, 5.0, 225.0, 2.0)  # Experiment I's gust, short: it lands a few cm off
    run(2.5)
    long(mav.MAV_CMD_NAV_LAND)
    run(60.0, lambda: not ap.armed)
    start = v.plant.x[:2].copy()
    assert np.linalg.norm(start - 1.0) > 0.02  # it landed a few cm off the objective
    second = fly_to_objective(5.0)
    assert v.t_s / SPEED < 3.0  # both gotos fall inside the command dedupe window (wall time)
    assert np.linalg.norm(ap.sp.target - 1.0) < 0.01, ap.sp.target  # the goto was flown (degE7: ~2 mm)
    assert np.linalg.norm(first - 1.0) < 0.02
    assert np.linalg.norm(second - 1.0) < 0.02, (start, second, ap.sp.target)
