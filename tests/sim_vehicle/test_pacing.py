"""Pacing (a late vehicle slows simulation time, never bursts), datagram packing and the PX4-style battery."""

from __future__ import annotations

import math

from link.codec import Codec
from link.command import CommandRequest
from link.dialect import mav
from sim_vehicle.vehicle.core import H_S, Vehicle, VehicleConfig
from sim_vehicle.vehicle.runner import DATAGRAM_BUDGET_B, MAX_LAG_S, Pacer, pack


def _run_paced(pacer: Pacer, wall_s: list[float], sim_s: float) -> tuple[float, list[int]]:
    """Tick whatever is due at each wall instant (a fake clock); the ticks per instant."""
    bursts = []
    for now in wall_s:
        n = 0
        while pacer.due(sim_s, now):
            sim_s += H_S
            n += 1
        bursts.append(n)
    return sim_s, bursts


def test_on_time_vehicle_keeps_speed_times_wall_time() -> None:
    p = Pacer(10.0, 0.0, 100.0)
    sim, bursts = _run_paced(p, [100.0 + 0.01 * i for i in range(1, 501)], 0.0)
    assert abs(sim - 50.0) <= H_S + 1e-9 and p.slip_s == 0.0
    assert max(bursts) <= 11  # 10 periods per 10 ms at 10x


def test_stalled_vehicle_drops_the_lag_instead_of_bursting() -> None:
    p = Pacer(1.0, 0.0, 0.0)
    sim, _ = _run_paced(p, [0.01 * i for i in range(1, 101)], 0.0)  # 1 s on time
    sim, bursts = _run_paced(p, [6.0, 6.01, 6.02], sim)  # then 5 s without a chance to run
    assert bursts[0] <= round(MAX_LAG_S / H_S) + 1  # at most MAX_LAG_S of catch-up, not 500 periods
    assert p.slips >= 1 and abs(p.slip_s - (5.0 - MAX_LAG_S)) < 0.02
    assert bursts[1:] == [1, 1]  # and on time again right after
    assert abs(sim - (6.02 - p.slip_s)) <= H_S + 1e-9


def test_pack_fills_datagrams_in_order_within_the_budget() -> None:
    frames = [bytes([i]) * (30 + 7 * i) for i in range(40)]
    dgs = pack(frames)
    assert b"".join(dgs) == b"".join(frames)
    assert all(len(d) <= DATAGRAM_BUDGET_B for d in dgs)
    assert len(dgs) == math.ceil(sum(map(len, frames)) / DATAGRAM_BUDGET_B)  # greedy is optimal here
    assert pack([b"x" * 2000, b"y"]) == [b"x" * 2000, b"y"]  # an oversized frame goes alone, unsplit
    assert pack([]) == []


def test_tick_split_keeps_answers_out_of_the_telemetry_and_in_sequence() -> None:
    v = Vehicle(VehicleConfig())
    v.autopilot.say("hello", mav.MAV_SEVERITY_INFO)
    telemetry, answers = v.tick_split(0.0)
    rx = Codec(sysid=255, compid=190)
    names_t = [f.name for f in rx.decode_datagram(b"".join(telemetry))]
    names_a = [f.name for f in rx.decode_datagram(b"".join(answers))]
    assert "HEARTBEAT" in names_t and "STATUSTEXT" not in names_t
    assert names_a == ["STATUSTEXT"]
    seqs = [f[4] for f in answers + telemetry]  # MAVLink 2 seq is byte 4; sent answers first
    assert seqs == [(seqs[0] + i) % 256 for i in range(len(seqs))]


def _cmd(v: Vehicle, command: int, params: tuple[float, ...]) -> int:
    res, _ = v.execute(CommandRequest(command=command, params=params, src_system=255, src_component=190,
                                      confirmation=0), 0.0)
    return res


def test_battery_drains_armed_as_sim_bat_drain_and_refills_disarmed_so_arming_never_runs_out() -> None:
    v = Vehicle(VehicleConfig())
    v.params.set("SIM_BAT_DRAIN", 2.0)  # full to empty in 2 s of simulation time
    v.params.set("SIM_BAT_MIN_PCT", 0.0)
    arm, disarm = (1.0,) + (0.0,) * 6, (0.0,) * 7
    for flight in range(30):  # a long day: 30 arm / disarm cycles, each draining the battery to empty
        assert _cmd(v, mav.MAV_CMD_COMPONENT_ARM_DISARM, arm) == mav.MAV_RESULT_ACCEPTED, (flight, v.autopilot.battery)
        for _ in range(100):  # 1 s armed on the ground: half the pack
            v.tick(0.0)
        assert abs(v.autopilot.battery - 0.5) < 0.02
        for _ in range(150):
            v.tick(0.0)
        assert v.autopilot.battery == 0.0
        assert _cmd(v, mav.MAV_CMD_COMPONENT_ARM_DISARM, disarm) == mav.MAV_RESULT_ACCEPTED
        v.tick(0.0)
        assert v.autopilot.battery == 1.0


def test_battery_never_below_sim_bat_min_pct() -> None:
    v = Vehicle(VehicleConfig())
    v.params.set("SIM_BAT_DRAIN", 1.0)
    assert v.params.get("SIM_BAT_MIN_PCT") == 50.0  # PX4's default floor
    assert _cmd(v, mav.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,) + (0.0,) * 6) == mav.MAV_RESULT_ACCEPTED
    for _ in range(300):
        v.tick(0.0)
    assert v.autopilot.battery == 0.5


def test_runner_starved_twice_says_so_once_and_slips_instead_of_bursting() -> None:
    """The real loop on a loopback socket; the event loop is blocked twice (a starved CPU, as the loop sees it)."""
    import asyncio
    import socket
    import time

    from sim_vehicle.vehicle.runner import VehicleRunner

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    port = rx.getsockname()[1]
    v = Vehicle(VehicleConfig())
    runner = VehicleRunner(v, (f"udpout://127.0.0.1:{port}",), speed=1.0)
    tick_wall_s: list[float] = []
    stall_end_s: list[float] = []
    tick = v.tick_split

    def counting(wall_s: float):  # noqa: ANN202
        tick_wall_s.append(wall_s)
        return tick(wall_s)

    v.tick_split = counting  # type: ignore[method-assign]

    async def scenario() -> None:
        task = asyncio.create_task(runner.run())
        await asyncio.sleep(0.3)
        for _ in range(2):
            time.sleep(0.8)  # blocks the loop: 80 periods are late
            stall_end_s.append(time.monotonic())
            await asyncio.sleep(0.3)
        runner.stop()
        await asyncio.wait_for(task, 5.0)

    asyncio.run(asyncio.wait_for(scenario(), 30.0))
    texts = []
    codec = Codec(sysid=255, compid=190)
    while True:
        try:
            data = rx.recv(65535)
        except BlockingIOError:
            break
        texts += [f.msg.text for f in codec.decode_datagram(data) if f.name == "STATUSTEXT"]
    rx.close()
    assert [t for t in texts if "behind real time" in t] == ["Sim behind real time: sim time slowed"]
    assert runner.pacer is not None and runner.pacer.slip_s >= 2 * (0.8 - MAX_LAG_S) - 0.05
    # in the 50 ms after a stall: at most MAX_LAG_S of catch-up plus the 50 ms themselves (the old loop ran all 80)
    bursts = [sum(1 for t in tick_wall_s if end <= t <= end + 0.05) for end in stall_end_s]
    assert all(n <= round((MAX_LAG_S + 0.05) / H_S) + 2 for n in bursts), bursts
