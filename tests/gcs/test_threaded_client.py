"""gcs.client.ThreadedVehicle against a real ``sim-vehicle``: the link keeps working while the caller's event
loop is blocked (what a slow TUI redraw on a loaded machine does), and the proxy behaves as a Vehicle.

Blocking is simulated by plain ``time.sleep``/``Future.result`` calls on the caller's loop thread; the
tests wait for progress with bounded polls, never assert how long anything took.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

import pytest

from gcs.client import CommandDenied, ThreadedVehicle, Vehicle
from gcs.recorder import Recorder
from gcs.recorder.reader import read_topics
from tests.interop.conftest import VehicleProc, vehicle_process  # noqa: F401  (fixture)

STEP_S = 10.0


def _block_until(pred: Callable[[], bool], timeout_s: float = STEP_S) -> bool:
    """Hold the calling thread (and its event loop) until ``pred()`` or the timeout; pred's last value."""
    deadline = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def test_state_and_acks_arrive_while_the_callers_loop_is_blocked(
        vehicle_process: Callable[..., VehicleProc], tmp_path) -> None:  # noqa: F811
    vp = vehicle_process(speed="1")
    path = tmp_path / "blocked.mcap"

    async def main() -> None:
        with Recorder(path) as rec:
            tv = await ThreadedVehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=STEP_S, recorder=rec)
            try:
                assert _block_until(lambda: tv.state.time_boot_ms is not None), "no telemetry"
                t0 = tv.state.time_boot_ms
                # the loop is blocked from here to the end of the next statement: only the link thread runs
                assert _block_until(lambda: tv.state.time_boot_ms >= t0 + 1500), (
                    "state stopped updating while the caller's loop was blocked")
                assert not tv.link.lost and tv.link.since_heartbeat_s is not None
                assert tv.link.since_heartbeat_s < 3.5
                # a command sent and answered entirely while this loop is blocked
                fut = tv._thread.submit(tv.vehicle.arm())
                assert fut.result(STEP_S) is None
                assert _block_until(lambda: tv.state.armed), "ARM acknowledged but not reported"
                await asyncio.wait_for(tv.disarm(), STEP_S)
            finally:
                await tv.close()

    asyncio.run(main())
    topics = read_topics(path)
    acks = [m for _, _, m in topics.get("/mavlink/COMMAND_ACK", [])]
    assert len(acks) >= 2, "the recording lost the ACKs"
    events = [m["data"] for _, _, m in topics.get("/gcs/events", []) if m["kind"] == "command"]
    assert [e["result"] for e in events][-2:] == ["MAV_RESULT_ACCEPTED"] * 2


def test_proxy_forwards_methods_errors_streams_and_cancellation(
        vehicle_process: Callable[..., VehicleProc]) -> None:  # noqa: F811
    vp = vehicle_process()

    async def main() -> None:
        async with await ThreadedVehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=STEP_S) as tv:
            assert tv.sysid == 1
            assert await asyncio.wait_for(tv.get_param("CTL_LAW"), STEP_S) == 2.0
            # an error raised on the link loop reaches the caller with its type
            with pytest.raises(ValueError, match="unknown control law"):
                await asyncio.wait_for(tv.set_law("nope"), STEP_S)
            # a stream carried across the threads
            got = []
            async for m in tv.messages("ATTITUDE"):
                got.append(m.time_boot_ms)
                if len(got) == 20:
                    break
            assert got == sorted(got) and len(set(got)) == 20
            # cancelling the caller's await cancels the operation on the link loop (no waiter left behind)
            task = asyncio.create_task(tv.get_all_params())
            await asyncio.sleep(0)
            task.cancel()
            with pytest.raises(asyncio.CancelledError):
                await task
            assert await asyncio.wait_for(tv.get_param("CTL_LAW"), STEP_S) == 2.0
            # a refused command keeps its error type: take-off while disarmed is DENIED
            with pytest.raises(CommandDenied):
                await asyncio.wait_for(tv.takeoff(), STEP_S)
            # the services are forwarded the same way: their coroutines run on the link loop
            assert await asyncio.wait_for(tv.param.get("CTL_LAW"), STEP_S) == 2.0
            with pytest.raises(CommandDenied):
                await asyncio.wait_for(tv.action.takeoff(), STEP_S)
            assert tv.mission.timeouts is tv.vehicle.mission.timeouts  # plain attributes read directly
        assert not tv._thread.alive

    asyncio.run(main())


def test_plain_vehicle_does_not_update_while_its_loop_is_blocked(
        vehicle_process: Callable[..., VehicleProc]) -> None:  # noqa: F811
    """The reason for ThreadedVehicle: the same wait with a Vehicle on the blocked loop sees nothing new."""
    vp = vehicle_process(speed="1")

    async def main() -> None:
        async with await Vehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=STEP_S) as v:
            while v.state.time_boot_ms is None:
                await asyncio.sleep(0.05)
            t0 = v.state.time_boot_ms
            assert not _block_until(lambda: v.state.time_boot_ms > t0, 1.0)

    asyncio.run(main())
