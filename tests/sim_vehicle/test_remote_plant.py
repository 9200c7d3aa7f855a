"""The seam's remote side: HIL_STATE_QUATERNION → our state, carrying it forward, sources, commands; the HIL
client in memory against the bridge; a Vehicle on a RemotePlant has no wind surface."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest

from link.codec import Codec
from link.dialect import mav
from link.frames import DEFAULT_HOME
from sim_vehicle.hil.fc.cli import build
from sim_vehicle.hil.fc.remote_plant import TRUTH_STALE_S, RemotePlant, state_from_hil_state
from sim_vehicle.hil.motors import PX4_TO_ROTOR, motor_command
from sim_vehicle.hil.simulator.bridge import Bridge, BridgeConfig
from sim_vehicle.hil.simulator.messages import hil_state_quaternion
from sim_vehicle.physics.sensors import isa_pressure_hpa
from sim_vehicle.vehicle.core import Vehicle, VehicleConfig

OMEGA_MAX = 2631.0


def _wire(msg):  # noqa: ANN001, ANN202 - through the codec: the wire's quantisation
    tx, rx = Codec(sysid=1, compid=25), Codec(sysid=1, compid=1)
    (frame,) = rx.decode(tx.encode(msg))
    return frame.msg


def _sensor(t_usec: int, pressure_hpa: float = 1006.0571):  # noqa: ANN202 - ISA 60 m: DEFAULT_HOME
    return _wire(mav.MAVLink_hil_sensor_message(t_usec, 0, 0, -9.80665, 0, 0, 0, 0.3001, -0.0449, 0.41,
                                                pressure_hpa, 0, 60, 15, 0x1BFF, 0))


def _gps(t_usec: int, lla: tuple[float, float, float], fix: int = 3):  # noqa: ANN202
    return _wire(mav.MAVLink_hil_gps_message(t_usec, fix, round(lla[0] * 1e7), round(lla[1] * 1e7),
                                             round(lla[2] * 1e3), 30, 40, 0, 0, 0, 0, 0, 10))


ZURICH = (47.397742, 8.545594, 488.0)  # jMAVSim's origin


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_truth_round_trip_within_the_wire_quantisation(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = np.concatenate([rng.uniform(-20, 20, 3), rng.uniform(-0.6, 0.6, 2), rng.uniform(-3, 3, 1),
                        rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)])
    plant = RemotePlant(home=DEFAULT_HOME, omega_max_rad_s=OMEGA_MAX)
    got = state_from_hil_state(_wire(hil_state_quaternion(123_000, x, np.zeros(3), np.zeros(3), DEFAULT_HOME)),
                               plant.frame)
    np.testing.assert_allclose(got[0:2], x[0:2], atol=0.012)  # degE7 ≈ 1.1 cm
    np.testing.assert_allclose(got[2], x[2], atol=0.0006)  # mm
    np.testing.assert_allclose(got[3:6], x[3:6], atol=1e-6)
    np.testing.assert_allclose(got[6:9], x[6:9], atol=0.006)  # cm/s
    np.testing.assert_allclose(got[9:12], x[9:12], atol=1e-5)  # Euler rates back from body rates


def test_truth_is_carried_forward_to_the_sensor_time_and_goes_stale() -> None:
    p = RemotePlant(home=DEFAULT_HOME, omega_max_rad_s=OMEGA_MAX)
    assert np.isnan(p.measure()).all()
    x = np.array([1.0, 2.0, 3.0, 0.0, 0.0, 0.5, 1.0, -2.0, 0.5, 0.0, 0.0, 0.2])
    p.on_sensor(_sensor(96_000))
    p.on_state(_wire(hil_state_quaternion(96_000, x, np.zeros(3), np.zeros(3), DEFAULT_HOME)))
    p.on_sensor(_sensor(100_000))
    p.update()
    assert p.using == "truth" and p.t_s == pytest.approx(0.1) and p.h_s == pytest.approx(0.004)
    np.testing.assert_allclose(p.measure()[:3], x[:3] + 0.004 * x[6:9], atol=0.012)
    assert p.measure()[5] == pytest.approx(0.5 + 0.004 * 0.2, abs=1e-5)
    t = 100_000
    while (t - 96_000) * 1e-6 <= TRUTH_STALE_S:  # no more truth: stale after TRUTH_STALE_S
        t += 4000
        p.on_sensor(_sensor(t))
        p.update()
    assert p.using == "estimator"


def test_sources_and_command_clipping() -> None:
    x = np.zeros(12)
    st = _wire(hil_state_quaternion(4000, x, np.zeros(3), np.zeros(3), DEFAULT_HOME))
    only_est = RemotePlant(home=DEFAULT_HOME, source="estimator", omega_max_rad_s=OMEGA_MAX)
    only_est.on_sensor(_sensor(4000))
    only_est.on_state(st)
    only_est.update()
    assert only_est.using == "none"  # no GPS yet: the estimator is not ready, the truth is not used
    only_truth = RemotePlant(home=DEFAULT_HOME, source="truth", omega_max_rad_s=OMEGA_MAX)
    only_truth.on_sensor(_sensor(4000))
    only_truth.update()
    assert only_truth.using == "none"
    only_truth.on_state(st)
    only_truth.update()
    assert only_truth.using == "truth"
    only_truth.step(np.array([-5.0, 1.0, 1e9, 4.0]))
    np.testing.assert_allclose(only_truth.command, [0.0, 1.0, OMEGA_MAX**2, 4.0])
    with pytest.raises(ValueError):
        RemotePlant(home=DEFAULT_HOME, source="magic", omega_max_rad_s=OMEGA_MAX)


def test_a_far_first_fix_becomes_home() -> None:
    p = RemotePlant(home=DEFAULT_HOME, omega_max_rad_s=OMEGA_MAX)
    zurich = ZURICH
    x = np.zeros(12)
    p.on_sensor(_sensor(4000, isa_pressure_hpa(zurich[2])))
    p.on_state(_wire(hil_state_quaternion(4000, x, np.zeros(3), np.zeros(3), zurich)))
    p.update()
    assert p.rehomed == pytest.approx(zurich, abs=1e-6)
    np.testing.assert_allclose(p.measure()[:3], 0.0, atol=0.02)


def _jmavsim_truth(t_usec: int, height_m: float):  # noqa: ANN202
    """HIL_STATE_QUATERNION as jMAVSim sends it (MAVLinkHILSystem.java): lat/lon right, alt = 1000·NED z (mm),
    i.e. −height with no origin, instead of the altitude AMSL in mm."""
    return _wire(mav.MAVLink_hil_state_quaternion_message(
        t_usec, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, round(ZURICH[0] * 1e7), round(ZURICH[1] * 1e7),
        round(-height_m * 1000), 0, 0, 0, 0, 0, 0, 0, 0))


def test_jmavsims_truth_is_refused_by_the_barometer_before_it_sets_home() -> None:
    """jMAVSim's truth altitude is its NED z: 488 m below its barometer at Zürich. Refused from the first one on:
    it neither flies nor sets home; the estimator flies, homed at the first GPS fix (Zürich, 488 m)."""
    p = RemotePlant(home=DEFAULT_HOME, omega_max_rad_s=OMEGA_MAX)
    baro = isa_pressure_hpa(ZURICH[2])
    p.on_sensor(_sensor(4000, baro))
    p.on_state(_jmavsim_truth(4000, 0.0))
    p.update()
    assert p.truth_rejected is not None and "488.0 m from its barometer" in p.truth_rejected
    assert p.using == "none" and p.rehomed is None and np.isnan(p.measure()).all()
    t = 4000
    for _ in range(5):
        t += 4000
        p.on_sensor(_sensor(t, baro))
        p.on_state(_jmavsim_truth(t, 0.0))
        p.on_gps(_gps(t, ZURICH))
        p.update()
    assert p.using == "estimator" and p.stats.truth_steps == 0 and p.stats.states == 6
    assert p.rehomed == pytest.approx(ZURICH, abs=1e-6)
    np.testing.assert_allclose(p.measure()[:3], 0.0, atol=0.05)


def test_a_truth_consistent_with_the_barometer_but_not_the_gps_is_refused_and_home_retaken() -> None:
    """Near sea level jMAVSim's truth passes the barometer (a few m off): the first 3D GPS fix catches it, and
    the home the truth had set is taken again from the GPS. A 2D fix does not judge."""
    p = RemotePlant(home=DEFAULT_HOME, omega_max_rad_s=OMEGA_MAX)
    sea = (ZURICH[0], ZURICH[1], 30.0)  # 30 m AMSL: the truth (alt 0) is 30 m off, under TRUTH_BARO_MAX_M
    baro = isa_pressure_hpa(sea[2])
    t = 4000
    p.on_sensor(_sensor(t, baro))
    p.on_state(_jmavsim_truth(t, 0.0))
    p.update()
    assert p.truth_rejected is None and p.using == "truth"
    assert p.rehomed == pytest.approx((ZURICH[0], ZURICH[1], 0.0), abs=1e-6)  # far from Suwon: home from the truth
    t += 4000
    p.on_sensor(_sensor(t, baro))
    p.on_gps(_gps(t, sea, fix=2))
    assert p.truth_rejected is None
    p.on_gps(_gps(t, sea))
    assert p.truth_rejected is not None and "30.0 m from its GPS fix" in p.truth_rejected
    assert p.rehomed == pytest.approx(sea, abs=1e-6)
    for _ in range(3):
        t += 4000
        p.on_sensor(_sensor(t, baro))
        p.on_state(_jmavsim_truth(t, 0.0))
        p.on_gps(_gps(t, sea))
        p.update()
    assert p.using == "estimator"
    np.testing.assert_allclose(p.measure()[:3], 0.0, atol=0.05)


def test_a_consistent_truth_is_flown_and_state_truth_flies_a_refused_one_anyway() -> None:
    x = np.zeros(12)
    x[2] = 1.0
    good = RemotePlant(home=DEFAULT_HOME, omega_max_rad_s=OMEGA_MAX)
    good.on_sensor(_sensor(4000, isa_pressure_hpa(DEFAULT_HOME[2] + 1.0)))
    good.on_state(_wire(hil_state_quaternion(4000, x, np.zeros(3), np.zeros(3), DEFAULT_HOME)))
    good.on_gps(_gps(4000, (DEFAULT_HOME[0], DEFAULT_HOME[1], DEFAULT_HOME[2] + 1.5)))
    good.update()
    assert good.truth_rejected is None and good.using == "truth" and good.measure()[2] == pytest.approx(1.0, abs=1e-3)
    forced = RemotePlant(home=DEFAULT_HOME, source="truth", omega_max_rad_s=OMEGA_MAX)
    forced.on_sensor(_sensor(4000, isa_pressure_hpa(ZURICH[2])))
    forced.on_state(_jmavsim_truth(4000, 2.0))
    forced.update()
    assert forced.truth_rejected is not None and forced.using == "truth"
    assert forced.rehomed == pytest.approx((ZURICH[0], ZURICH[1], -2.0), abs=1e-6)  # its NED z, taken as asked


def test_the_client_says_once_why_it_does_not_fly_the_truth() -> None:
    c = _client()
    rx = Codec(sysid=255, compid=190)
    tx = Codec(sysid=1, compid=51)
    baro = isa_pressure_hpa(ZURICH[2])
    texts = []
    for k in range(1, 4):
        chunk = tx.encode(mav.MAVLink_hil_sensor_message(4000 * k, 0, 0, -9.80665, 0, 0, 0, 0.2, 0.0, 0.4, baro, 0,
                                                         488, 15, 0x1BFF, 0))
        chunk += tx.encode(_jmavsim_truth(4000 * k, 0.0))
        out = c.receive_sim(chunk, 0.0)
        texts += [f.msg.text for f in rx.decode(b"".join(out.to_gcs)) if f.name == "STATUSTEXT"]
    said = [t.text for t in c.vehicle.autopilot.statustexts] + texts
    assert said.count("Sim truth disagrees with sensors: estimator") == 1


def _client(state: str = "auto"):  # noqa: ANN202
    return build(argparse.Namespace(home=None, airframe="mambo", state=state, law="astrl", preset="default", seed=0,
                                    sim="tcpout://127.0.0.1:4560"))


def test_vehicle_on_a_remote_plant_has_no_wind_surface_and_one_process_keeps_it() -> None:
    c = _client()
    v = c.vehicle
    assert not v.simulates_wind and "SIM_WIND_SPD" not in v.params.names
    assert mav.MAVLINK_MSG_ID_WIND_COV not in v.telemetry.builders
    assert mav.MAVLINK_MSG_ID_WIND_COV not in v.telemetry.intervals_s
    from link.command import CommandRequest

    req = CommandRequest(command=mav.MAV_CMD_USER_1, params=(3.0, 5.0, 225.0, 0.0, 0.0, math.nan, math.nan),
                         src_system=255, src_component=190, is_int=False, frame=0, x=0, y=0, confirmation=0)
    assert v.execute(req, 0.0)[0] == mav.MAV_RESULT_UNSUPPORTED
    one = Vehicle(VehicleConfig())
    assert one.simulates_wind and "SIM_WIND_SPD" in one.params.names
    assert mav.MAVLINK_MSG_ID_WIND_COV in one.telemetry.intervals_s
    assert one.execute(req, 0.0)[0] == mav.MAV_RESULT_ACCEPTED


def test_hil_client_against_the_bridge_in_memory() -> None:
    b = Bridge(BridgeConfig(seed=3))
    c = _client()
    b.fc_connected("mem")
    greet = Codec(sysid=1, compid=25).decode(b"".join(c.connected()))
    assert [(f.name, getattr(f.msg, "command", None)) for f in greet] == [("COMMAND_LONG", 511), ("HEARTBEAT", None)]
    assert (greet[0].msg.param1, greet[0].msg.param2) == (115, 5000)
    b.receive_fc(b"".join(c.connected()), 0.0)
    assert b.state_interval_usec == 5000
    rx = Codec(sysid=255, compid=1)
    ap = c.vehicle.autopilot
    replies = []
    for k in range(1, 1001):
        out = b.step(0.0)
        r = c.receive_sim(b"".join(out.to_fc), 0.0)
        msgs = [f.msg for f in rx.decode(b"".join(r.to_sim))]
        (reply,) = [m for m in msgs if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
        assert reply.time_usec == 4000 * k and reply.flags == 1
        replies.append(reply)
        b.receive_fc(b"".join(r.to_sim), 0.0)
        if k == 100:
            assert ap.arm(True, False) == mav.MAV_RESULT_ACCEPTED
            assert ap.start_takeoff(1.0) == mav.MAV_RESULT_ACCEPTED
    assert b.phase.name == "LOCKSTEP" and b.stats.stale_replies == 0
    assert {r.mode for r in replies[:99]} == {1} and all(max(r.controls) == 0.0 for r in replies[:99])
    assert {r.mode for r in replies[100:]} == {129}
    last = replies[-1]
    cmd = motor_command(list(last.controls), last.mode, c.vehicle.airframe.omega_max)
    np.testing.assert_allclose(cmd.w_sq, c.plant.command, rtol=1e-6)  # PX4 motor order ↔ our rotors
    assert [PX4_TO_ROTOR[i] for i in range(4)] == [2, 0, 3, 1]
    assert b.plant.x[2] > 0.5  # it climbs toward 1 m in the bridge's plant
    assert abs(c.plant.x[2] - b.plant.x[2]) < 0.02  # and the autopilot sees it (ground truth)


@pytest.mark.parametrize("seed", [0, 1])
def test_fast_hil_state_quaternion_matches_the_vector_helpers(seed: int) -> None:
    from link.frames import enu_to_geodetic, enu_to_ned, euler_enu_to_ned, flu_to_frd, quaternion_from_euler
    from sim_vehicle.physics.sensors import G0, body_rates_flu, specific_force_frd

    rng = np.random.default_rng(seed)
    x = np.concatenate([rng.uniform(-50, 50, 3), rng.uniform(-0.7, 0.7, 3), rng.uniform(-3, 3, 6)])
    acc, wind = rng.uniform(-5, 5, 3), rng.uniform(-5, 5, 3)
    m = hil_state_quaternion(8000, x, acc, wind, DEFAULT_HOME)
    np.testing.assert_allclose(m.attitude_quaternion, quaternion_from_euler(*euler_enu_to_ned(*x[3:6])), atol=1e-12)
    np.testing.assert_allclose([m.rollspeed, m.pitchspeed, m.yawspeed], flu_to_frd(body_rates_flu(x)), atol=1e-12)
    lat, lon, alt = enu_to_geodetic(x[:3], DEFAULT_HOME)
    assert abs(m.lat - round(lat * 1e7)) <= 1 and abs(m.lon - round(lon * 1e7)) <= 1 and abs(m.alt - alt * 1e3) < 2
    np.testing.assert_allclose([m.vx, m.vy, m.vz], np.round(enu_to_ned(x[6:9]) * 100), atol=1)
    f = specific_force_frd(x, acc) / G0 * 1000.0
    np.testing.assert_allclose([m.xacc, m.yacc, m.zacc], np.round(f), atol=1)
    assert m.true_airspeed == round(float(np.linalg.norm(x[6:9] - wind)) * 100)


def test_iris_airframe_flies_the_iris_bridge() -> None:
    """``--airframe iris``: the controllers get the Iris model (scaled gains) and its rotor limits."""
    from sim_vehicle.physics.airframes import IRIS

    b = Bridge(BridgeConfig(airframe="iris"))
    c = build(argparse.Namespace(home=None, airframe="iris", state="auto", law="astrl", preset="default", seed=0,
                                 sim="tcpout://127.0.0.1:4560"))
    assert c.vehicle.airframe is IRIS and c.vehicle.autopilot.tunings["astrl"].model.m == IRIS.m
    b.fc_connected("mem")
    b.receive_fc(b"".join(c.connected()), 0.0)
    ap = c.vehicle.autopilot
    for k in range(1, 250 * 12):
        r = c.receive_sim(b"".join(b.step(0.0).to_fc), 0.0)
        b.receive_fc(b"".join(r.to_sim), 0.0)
        if k == 125:
            assert ap.arm(True, False) == 0 and ap.start_takeoff(1.5) == 0
        if k == 250 * 6:
            assert ap.reposition(np.array([2.0, 1.0, 1.5]), None) == 0
    np.testing.assert_allclose(b.plant.x[:3], [2.0, 1.0, 1.5], atol=0.05)
    assert np.all(np.abs(b.plant.x[3:5]) < 0.05)


def test_the_estimators_declination_follows_home_and_a_rehome() -> None:
    """The fallback estimator steers yaw to the WMM declination at home (as PX4's EKF2 looks it up at its
    position), also when a far first fix moves home: Suwon −8.9°, Zurich +3.55° (tests/sim_vehicle/
    test_hil_sensors.py checks the field itself against NOAA's table)."""
    zurich = (47.397742, 8.545594, 488.0)
    assert math.degrees(RemotePlant(home=DEFAULT_HOME, omega_max_rad_s=OMEGA_MAX).est.c.declination_rad) \
        == pytest.approx(-8.91, abs=0.01)
    p = RemotePlant(home=DEFAULT_HOME, omega_max_rad_s=OMEGA_MAX)
    b = Bridge(BridgeConfig(home=zurich))
    p.on_state(hil_state_quaternion(4000, b.plant.x, np.zeros(3), np.zeros(3), zurich))
    assert p.rehomed is not None
    assert math.degrees(p.est.c.declination_rad) == pytest.approx(3.55, abs=0.01)


def test_a_simulator_restart_in_flight_disarms_and_says_so() -> None:
    """Simulation time going back is a new simulator (a new world, its vehicle at rest at home): the autopilot
    disarms instead of taking off again by itself, and tells the ground station (STATUSTEXT CRITICAL)."""
    c = _client()
    ap = c.vehicle.autopilot

    def fly(b: Bridge, steps: int, on_step=None) -> list:  # noqa: ANN001
        b.fc_connected("mem")
        b.receive_fc(b"".join(c.connected()), 0.0)
        frames = []
        for k in range(1, steps + 1):
            r = c.receive_sim(b"".join(b.step(0.0).to_fc), 0.0)
            frames += Codec(sysid=255, compid=190).decode(b"".join(r.to_gcs))
            b.receive_fc(b"".join(r.to_sim), 0.0)
            if on_step:
                on_step(k)
        return frames

    first = Bridge(BridgeConfig(seed=1))
    fly(first, 250 * 4, lambda k: k == 100 and (ap.arm(True, False), ap.start_takeoff(1.0)))
    assert ap.armed and ap.in_air and first.plant.x[2] > 0.8
    second = Bridge(BridgeConfig(seed=2))  # restarted: its clock starts at 0 again
    frames = fly(second, 250 * 2)
    assert c.stats.time_jumps == 1 and not ap.armed and ap.landed_state == 1  # MAV_LANDED_STATE_ON_GROUND
    texts = [(f.msg.severity, f.msg.text) for f in frames if f.name == "STATUSTEXT"]
    assert (mav.MAV_SEVERITY_CRITICAL, "Simulator restarted: clock went back") in texts
    assert second.plant.x[2] < 0.05  # the new world's vehicle stays on the ground


def test_a_repeated_sensor_time_gets_the_last_command_again_and_is_no_restart() -> None:
    """jMAVSim free-running stamps HIL_SENSOR in whole ms and now and then sends two of the same time: each is
    answered (the last command, its own time_usec), no control step runs for the repeat, nothing disarms."""
    b = Bridge(BridgeConfig(seed=4))
    c = _client()
    ap = c.vehicle.autopilot
    rx = Codec(sysid=255, compid=1)
    b.fc_connected("mem")
    b.receive_fc(b"".join(c.connected()), 0.0)
    for k in range(1, 501):
        out = b.step(0.0)
        chunk = b"".join(out.to_fc)
        r = c.receive_sim(chunk, 0.0)
        b.receive_fc(b"".join(r.to_sim), 0.0)
        if k == 100:
            assert ap.arm(True, False) == 0 and ap.start_takeoff(1.0) == 0
    steps, sensors = c.plant.stats.truth_steps, c.plant.stats.sensors
    last = [f.msg for f in rx.decode(b"".join(r.to_sim)) if f.name == "HIL_ACTUATOR_CONTROLS"][-1]
    again = c.receive_sim(chunk, 0.0)  # the same HIL_SENSOR (and its GPS/state) once more
    (reply,) = [f.msg for f in rx.decode(b"".join(again.to_sim)) if f.name == "HIL_ACTUATOR_CONTROLS"]
    assert c.stats.repeats == 1 and c.stats.time_jumps == 0 and ap.armed
    assert (c.plant.stats.truth_steps, c.plant.stats.sensors) == (steps, sensors)
    assert reply.time_usec == last.time_usec and list(reply.controls) == list(last.controls)
    assert reply.mode == 129 and max(reply.controls) > 0.0
    b.receive_fc(b"".join(again.to_sim), 0.0)
    for _ in range(5):
        b.receive_fc(b"".join(c.receive_sim(b"".join(b.step(0.0).to_fc), 0.0).to_sim), 0.0)
    assert c.plant.stats.truth_steps == steps + 5 and ap.armed and c.stats.time_jumps == 0


def test_one_process_wind_cov_altitude_is_amsl() -> None:
    v = Vehicle(VehicleConfig())
    rx = Codec(sysid=255, compid=190)
    winds = [f.msg for _ in range(60) for f in rx.decode(b"".join(v.tick(0.0))) if f.name == "WIND_COV"]
    assert winds and all(abs(w.wind_alt - DEFAULT_HOME[2]) < 0.05 for w in winds)  # on the ground at home
