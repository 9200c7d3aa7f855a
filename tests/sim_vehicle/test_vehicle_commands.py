"""Commands to the sans-IO vehicle, in memory (``vehicle_harness``): the takeoff rules, the gust command's
accept/deny table (the exact COMMAND_ACK result of every case, NaN / ±inf / out of range), and the control-law
switch (CTL_LAW): the first controller output after a switch continues the last one before it (bumpless)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from link.dialect import mav
from link.profile import GustCommand, GustError
from sim_vehicle.vehicle.core import VehicleConfig
from tests.sim_vehicle.vehicle_harness import AUTO_LOITER, AUTO_TAKEOFF, NAN, GroundLink, position_ned

ACCEPTED, DENIED, UNSUPPORTED = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED, mav.MAV_RESULT_UNSUPPORTED
TAKEOFF = mav.MAV_CMD_NAV_TAKEOFF
GUST = mav.MAV_CMD_USER_1
INF = math.inf
HOME_ALT_M = VehicleConfig().home[2]
LAWS = ("csmc", "tsta", "astrl", "pid")  # CTL_LAW codes 0..3
CTL_ATT_D, CTL_LAW = slice(34, 36), 37  # CTL array: U1 at 0, desired roll/pitch, law code


def armed_link(**kw: object) -> GroundLink:
    link = GroundLink(**kw)  # type: ignore[arg-type]
    link.step(1)
    assert link.arm() == ACCEPTED
    return link


# ------------------------------------------------------------------ takeoff
@pytest.mark.parametrize(("p7", "result", "text"), [
    (NAN, ACCEPTED, "Takeoff to 2.5 m"),  # MIS_TAKEOFF_ALT's default
    (5.0, ACCEPTED, "Takeoff to 5.0 m"),  # at or below the home altitude: a height above home
    (HOME_ALT_M + 3.0, ACCEPTED, "Takeoff to 3.0 m"),  # above it: AMSL, as PX4 reads it
    (0.3, ACCEPTED, "Takeoff to 0.3 m"),
    (0.2, DENIED, "Takeoff denied: altitude 0.2 m"),
    (0.0, DENIED, "Takeoff denied: altitude 0.0 m"),
    (-3.0, DENIED, "Takeoff denied: altitude -3.0 m"),
    (HOME_ALT_M + 100.5, DENIED, "Takeoff denied: altitude 100.5 m"),
    (INF, DENIED, None),
    (-INF, DENIED, None),
])
def test_takeoff_altitude_rules(p7: float, result: int, text: str | None) -> None:
    link = armed_link()
    mark = len(link.log)
    assert link.command(TAKEOFF, NAN, NAN, NAN, NAN, NAN, NAN, p7) == result
    if text is not None:
        assert text in link.statustexts(mark)
    mode = link.heartbeat().custom_mode
    assert (mode == AUTO_TAKEOFF) == (result == ACCEPTED)


def test_takeoff_disarmed_is_denied() -> None:
    link = GroundLink()
    link.step(1)
    mark = len(link.log)
    assert link.command(TAKEOFF) == DENIED
    assert "Takeoff denied: disarmed" in link.statustexts(mark)
    assert link.landed_state() == mav.MAV_LANDED_STATE_ON_GROUND


def test_takeoff_while_flying_is_denied() -> None:
    link = GroundLink()
    link.fly_to_hover()
    mark = len(link.log)
    assert link.command(TAKEOFF, NAN, NAN, NAN, NAN, NAN, NAN, 4.0) == DENIED
    assert "Takeoff denied: already flying" in link.statustexts(mark)


def test_takeoff_climbs_to_mis_takeoff_alt_and_then_holds() -> None:
    link = GroundLink()
    assert link.set_param("MIS_TAKEOFF_ALT", 1.5) == 1.5
    link.step(1)
    assert link.arm() == ACCEPTED
    assert link.command(TAKEOFF) == ACCEPTED
    assert link.landed_state() == mav.MAV_LANDED_STATE_TAKEOFF
    link.until_text("Takeoff complete", max_s=10.0)
    assert position_ned(link)[2] == pytest.approx(-1.5, abs=0.15)
    assert link.heartbeat().custom_mode == AUTO_LOITER
    assert link.landed_state() == mav.MAV_LANDED_STATE_IN_AIR
    link.step_s(2.0)  # holds there
    assert position_ned(link)[2] == pytest.approx(-1.5, abs=0.15)


# ------------------------------------------------------------------ other commands
def test_unknown_command_is_unsupported_even_with_infinite_params() -> None:
    link = GroundLink()
    link.step(1)
    assert link.command(mav.MAV_CMD_DO_SET_SERVO, 1, 1500) == UNSUPPORTED
    assert link.command(mav.MAV_CMD_DO_SET_SERVO, INF, 1500) == UNSUPPORTED


def test_land_on_the_ground_is_accepted_and_rtl_denied() -> None:
    link = armed_link()
    assert link.command(mav.MAV_CMD_NAV_LAND) == ACCEPTED
    assert link.command(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH) == DENIED
    assert link.landed_state() == mav.MAV_LANDED_STATE_ON_GROUND


def test_set_mode_needs_the_custom_flag_and_a_mode_we_fly() -> None:
    link = armed_link()
    assert link.command(mav.MAV_CMD_DO_SET_MODE, 0, 3, 0) == DENIED  # no MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    mark = len(link.log)
    assert link.set_mode(1) == DENIED  # MANUAL
    assert "Mode 1/0 not supported" in link.statustexts(mark)
    assert link.set_mode(3) == ACCEPTED  # POSCTL
    assert link.heartbeat().custom_mode == 3 << 16


# ------------------------------------------------------------------ gust
def wind_ned(link: GroundLink) -> np.ndarray:
    m = link.latest("WIND_COV")
    return np.array([m.wind_x, m.wind_y, m.wind_z])


GUST_CASES = [  # (p1 min m/s, p2 max, p3 from deg, p4 duration s, p5 vertical m/s, p6, p7) -> ACK result
    ((2.0, 4.0, 90.0, 0.0, 0.0, NAN, NAN), ACCEPTED),
    ((2.0, 4.0, 90.0, NAN, NAN, NAN, NAN), ACCEPTED),  # NaN duration / vertical: 0
    ((3.0, 3.0, 450.0, 5.0, 1.0, NAN, NAN), ACCEPTED),  # direction normalised to 90
    ((30.0, 30.0, 0.0, 0.0, -10.0, NAN, NAN), ACCEPTED),  # the limits themselves
    ((0.0, 0.0, NAN, NAN, NAN, NAN, NAN), ACCEPTED),  # clear
    ((NAN, 4.0, 90.0, 0.0, 0.0, NAN, NAN), DENIED),
    ((2.0, NAN, 90.0, 0.0, 0.0, NAN, NAN), DENIED),
    ((2.0, 4.0, NAN, 0.0, 0.0, NAN, NAN), DENIED),
    ((INF, 4.0, 90.0, 0.0, 0.0, NAN, NAN), DENIED),  # ±inf never means anything, in any param: denied
    ((2.0, 4.0, 90.0, INF, 0.0, NAN, NAN), DENIED),  # before the gust is looked at (no STATUSTEXT)
    ((2.0, 4.0, 90.0, 0.0, -INF, NAN, NAN), DENIED),
    ((2.0, 4.0, 90.0, 0.0, 0.0, NAN, INF), DENIED),
    ((4.0, 2.0, 90.0, 0.0, 0.0, NAN, NAN), DENIED),  # min > max
    ((-1.0, 2.0, 90.0, 0.0, 0.0, NAN, NAN), DENIED),
    ((2.0, 30.5, 90.0, 0.0, 0.0, NAN, NAN), DENIED),
    ((2.0, 4.0, 90.0, -1.0, 0.0, NAN, NAN), DENIED),
    ((2.0, 4.0, 90.0, 0.0, 10.5, NAN, NAN), DENIED),
]


@pytest.mark.parametrize(("params", "result"), GUST_CASES)
def test_gust_command_ack(params: tuple[float, ...], result: int) -> None:
    link = GroundLink()
    link.step(1)
    mark = len(link.log)
    assert link.command(GUST, *params) == result
    texts = [t for t in link.statustexts(mark) if t.startswith("Gust")]
    if any(math.isinf(p) for p in params):
        assert texts == []
        return
    assert len(texts) == 1, link.statustexts(mark)
    assert texts[0].startswith("Gust denied") == (result == DENIED), texts
    if result == DENIED:  # the whole reason, however long (MAVLink 2 chunks on the wire, joined here)
        with pytest.raises(GustError) as exc:
            GustCommand.from_params(params)
        assert texts[0] == f"Gust denied: {exc.value}"


def test_accepted_gust_blows_from_its_direction_within_its_speeds() -> None:
    link = GroundLink()
    link.step(1)
    assert link.command(GUST, 2.0, 4.0, 90.0, 0.0, 1.0) == ACCEPTED
    assert "Gust 2.0-4.0 m/s from 90 deg" in link.statustexts()
    for _ in range(5):
        w = wind_ned(link)  # toward: a wind from the east blows west (NED y < 0)
        assert 2.0 - 1e-3 <= math.hypot(w[0], w[1]) <= 4.0 + 1e-3, w
        assert math.degrees(math.atan2(-w[1], -w[0])) % 360.0 == pytest.approx(90.0, abs=1e-3)
        assert w[2] == pytest.approx(-1.0, abs=1e-4)  # 1 m/s up is NED z -1


def test_denied_gust_leaves_the_active_gust_alone_and_clear_ends_it() -> None:
    link = GroundLink()
    link.step(1)
    assert link.command(GUST, 3.0, 3.0, 180.0) == ACCEPTED
    assert link.command(GUST, 3.0, 40.0, 180.0) == DENIED
    assert wind_ned(link) == pytest.approx([3.0, 0.0, 0.0], abs=1e-3)  # from the south: toward north
    assert link.command(GUST, 0.0, 0.0) == ACCEPTED
    assert "Gust cleared" in link.statustexts()
    link.step(2)
    assert wind_ned(link) == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)


def test_gust_duration_is_simulation_time() -> None:
    link = GroundLink(speed=0.25)  # wall time 4x faster than simulation time
    link.step(1)
    t0_s = link.t_s
    assert link.command(GUST, 5.0, 5.0, 0.0, 0.5) == ACCEPTED
    link.step_s(1.0)
    speeds = [(r.t_s - t0_s, math.hypot(r.msg.wind_x, r.msg.wind_y)) for r in link.received("WIND_COV")
              if r.t_s > t0_s]
    assert [s for dt, s in speeds if dt < 0.5 - 1e-6] and all(s == pytest.approx(5.0) for dt, s in speeds
                                                             if dt < 0.5 - 1e-6), speeds
    assert all(s == 0.0 for dt, s in speeds if dt > 0.5 + 0.011), speeds


# ------------------------------------------------------------------ control law
def ctl_stream(link: GroundLink) -> None:
    """The CTL array every control period (10 ms) instead of 50 Hz."""
    ctl_id = mav.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY
    assert link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, ctl_id, 10_000) == ACCEPTED


def ctl_samples(link: GroundLink, since: int = 0) -> np.ndarray:
    return np.array([list(r.msg.data[:38]) for r in link.received("DEBUG_FLOAT_ARRAY", since)])


@pytest.mark.parametrize(("old", "new"), [("astrl", "tsta"), ("tsta", "astrl"), ("pid", "astrl"),
                                          ("astrl", "pid"), ("pid", "tsta")])
def test_law_switch_in_flight_is_bumpless(old: str, new: str) -> None:
    """In a steady 4 m/s wind the integrators carry the wind's share of the tilt; a switch that started the
    new law's integrators at 0 would jump the desired tilt by ~0.1 rad. The handover makes the first output
    after the switch continue the last one before it: the jump stays within one period's noise."""
    link = GroundLink(VehicleConfig(law=old))
    assert link.set_param("SIM_WIND_SPD", 4.0) == 4.0
    assert link.set_param("SIM_WIND_DIR", 45.0) == 45.0
    link.fly_to_hover()
    ctl_stream(link)
    link.step_s(3.0)  # settled in the wind
    before = ctl_samples(link)[-100:]
    assert np.all(before[:, CTL_LAW] == LAWS.index(old))
    tilt = before[-1, CTL_ATT_D]
    assert np.hypot(*tilt) > 0.1, tilt  # leaning into the wind: the integrators hold a real share

    mark = len(link.log)
    assert link.set_param("CTL_LAW", LAWS.index(new)) == LAWS.index(new)
    assert f"Control law {new.upper()}" in link.statustexts(mark)
    link.step(10)
    after = ctl_samples(link, mark)
    assert after[0, CTL_LAW] == LAWS.index(new)

    # Thrust: the step at the switch is no larger than a period-to-period change of either law in the
    # second around it (sensor noise); the same for the torques U2..U4 when the new law has attitude
    # integrators to carry them (the default PID has none: its torques start from its own P and D terms).
    link.step(90)
    after = ctl_samples(link, mark)
    inputs = slice(0, 1) if new == "pid" else slice(0, 4)
    natural = np.maximum(np.max(np.abs(np.diff(before[:, inputs], axis=0)), axis=0),
                         np.max(np.abs(np.diff(after[:, inputs], axis=0)), axis=0))
    jump = np.abs(after[0, inputs] - before[-1, inputs])
    assert np.all(jump <= natural), (jump, natural)
    jump_tilt = np.abs(after[0, CTL_ATT_D] - before[-1, CTL_ATT_D])
    assert np.all(jump_tilt <= 0.03), jump_tilt
    # and it stays continued: the mean desired tilt of the next 10 periods is the mean of the last 10
    assert np.abs(after[:10, CTL_ATT_D].mean(axis=0) - before[-10:, CTL_ATT_D].mean(axis=0)) == pytest.approx(
        [0.0, 0.0], abs=0.02)


def test_ctl_law_out_of_range_is_rejected_and_the_law_stays() -> None:
    link = GroundLink()
    link.step(1)
    mark = len(link.log)
    assert link.set_param("CTL_LAW", 4) == LAWS.index("astrl")
    assert link.received("PARAM_ERROR", mark)
    ctl_stream(link)
    link.step(3)
    assert ctl_samples(link)[-1, CTL_LAW] == LAWS.index("astrl")
