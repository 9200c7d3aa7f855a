"""Three real ground stations that upload and download one mission, for the lossy-link tests and bench:
our ``gcs.client``, a plain pymavlink client and MAVSDK-Python's ``mission_raw`` (gRPC, at its defaults).

The pymavlink client does what the mission protocol describes and no more: every step (COUNT, LIST, one
item request, the final ACK) is re-sent at most 5 times; it waits 1.5 s for COUNT, the first request and
the final ACK and 0.25 s for an item. Every function returns ``(ok, detail)``; every wait is bounded.
"""

from __future__ import annotations

import asyncio
import math
import random
import time
from typing import Any

from link.dialect import mav
from link.mission import MissionItem, MissionTimeouts

GLOBAL_REL_INT = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def make_mission(seed: int, n: int = 100) -> list[MissionItem]:
    """``n`` NAV_WAYPOINTs around Zurich, different for every seed (seq 0 current, as MAVSDK requires)."""
    rng = random.Random(seed)
    lat0, lon0 = 473_977_000 + rng.randrange(-10_000, 10_000), 85_455_000 + rng.randrange(-10_000, 10_000)
    return [MissionItem(seq=i, frame=GLOBAL_REL_INT, command=mav.MAV_CMD_NAV_WAYPOINT, current=int(i == 0),
                        autocontinue=1, param1=float(rng.randrange(0, 3)), param2=rng.randrange(4, 20) / 4,
                        param3=0.0, param4=math.nan, x=lat0 + rng.randrange(-5000, 5000),
                        y=lon0 + rng.randrange(-5000, 5000), z=float(rng.randrange(3, 40)))
            for i in range(n)]


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def same_items(got: list[Any], want: list[MissionItem]) -> str:
    """"" if ``got`` (objects with MISSION_ITEM_INT fields) equals ``want``, else what differs first."""
    if len(got) != len(want):
        return f"{len(got)} items, expected {len(want)}"
    for g, w in zip(got, want, strict=True):  # the lengths are equal (checked above)
        for name in ("seq", "frame", "command", "autocontinue", "param1", "param2", "param3", "param4", "x", "y", "z"):
            if not _same(float(getattr(g, name)), float(getattr(w, name))):
                return f"item {w.seq}: {name} {getattr(g, name)!r} != {getattr(w, name)!r}"
    return ""


# ------------------------------------------------------------------ gcs.client
async def _gcs(port: int, items: list[MissionItem], timeouts: MissionTimeouts | None) -> tuple[bool, str]:
    from gcs.client import Vehicle
    from gcs.client.errors import GcsError

    v = await Vehicle.connect(f"udpin://127.0.0.1:{port}", timeout_s=20.0)
    try:
        t0 = time.monotonic()
        kw = {} if timeouts is None else {"timeouts": timeouts}
        await v.upload_mission(items, **kw)
        got = await v.download_mission(**kw)
        diff = same_items(got, items)
        return not diff, diff or f"{time.monotonic() - t0:.1f} s"
    except GcsError as exc:
        return False, str(exc)
    finally:
        await v.close()


def run_gcs(port: int, items: list[MissionItem], timeouts: MissionTimeouts | None = None) -> tuple[bool, str]:
    return asyncio.run(asyncio.wait_for(_gcs(port, items, timeouts), 300.0))


# ------------------------------------------------------------------ plain pymavlink
class _Plain:
    def __init__(self, port: int) -> None:
        from pymavlink import mavutil

        self.m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=250, source_component=190)
        if self.m.wait_heartbeat(timeout=20) is None:
            raise TimeoutError("no heartbeat")
        self.ts, self.tc = self.m.target_system, 1

    def wait(self, types: list[str], timeout_s: float, ok: Any) -> Any:
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            msg = self.m.recv_match(type=types, blocking=True, timeout=left)
            if msg is not None and msg.get_srcSystem() == self.ts and ok(msg):
                return msg
        return None

    def step(self, send: Any, types: list[str], timeout_s: float, ok: Any) -> Any:
        for _ in range(1 + 5):  # the first send and 5 re-sends
            send()
            msg = self.wait(types, timeout_s, ok)
            if msg is not None:
                return msg
        raise TimeoutError(f"no {types} after 6 tries")

    def upload(self, items: list[MissionItem]) -> None:
        """The vehicle drives: answer each request; after 1.5 s of silence re-send what was sent last."""
        mv, kinds = self.m.mav, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"]
        resend: Any = lambda: mv.mission_count_send(self.ts, self.tc, len(items), 0)  # noqa: E731
        resend()
        silent = 0
        while True:
            msg = self.wait(kinds, 1.5, lambda m: getattr(m, "mission_type", 0) == 0)
            if msg is None:
                silent += 1
                if silent > 5:
                    raise TimeoutError("upload: no answer after 5 re-sends")
                resend()
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type != mav.MAV_MISSION_ACCEPTED:
                    raise RuntimeError(f"upload ended with MISSION_ACK {msg.type}")
                return
            if not 0 <= msg.seq < len(items):
                continue
            silent = 0
            item = items[msg.seq]
            resend = lambda it=item: mv.send(it.to_message(self.ts, self.tc))  # noqa: E731
            resend()

    def download(self) -> list[Any]:
        mv = self.m.mav
        count = self.step(lambda: mv.mission_request_list_send(self.ts, self.tc, 0), ["MISSION_COUNT"], 1.5,
                          lambda m: m.mission_type == 0).count
        got = []
        for seq in range(count):
            got.append(self.step(lambda s=seq: mv.mission_request_int_send(self.ts, self.tc, s, 0),
                                 ["MISSION_ITEM_INT"], 0.25, lambda m, s=seq: m.seq == s))
        mv.mission_ack_send(self.ts, self.tc, mav.MAV_MISSION_ACCEPTED, 0)
        return got

    def close(self) -> None:
        self.m.close()


def run_pymavlink(port: int, items: list[MissionItem]) -> tuple[bool, str]:
    c = _Plain(port)
    try:
        t0 = time.monotonic()
        c.upload(items)
        diff = same_items(c.download(), items)
        return not diff, diff or f"{time.monotonic() - t0:.1f} s"
    except (TimeoutError, RuntimeError) as exc:
        return False, str(exc)
    finally:
        c.close()


# ------------------------------------------------------------------ MAVSDK-Python (gRPC), mission_raw
async def _mavsdk(port: int, grpc_port: int, items: list[MissionItem]) -> tuple[bool, str]:
    from mavsdk_grpc import System
    from mavsdk_grpc.mission_raw import MissionItem as RawItem
    from mavsdk_grpc.mission_raw import MissionRawError

    drone = System(port=grpc_port)
    await asyncio.wait_for(drone.connect(system_address=f"udpin://127.0.0.1:{port}"), 30)
    try:
        async def connected() -> None:
            async for state in drone.core.connection_state():
                if state.is_connected:
                    return

        await asyncio.wait_for(connected(), 30)
        raw = [RawItem(i.seq, i.frame, i.command, i.current, i.autocontinue, i.param1, i.param2, i.param3,
                       i.param4, i.x, i.y, i.z, i.mission_type) for i in items]
        t0 = time.monotonic()
        await asyncio.wait_for(drone.mission_raw.upload_mission(raw), 120)
        got = await asyncio.wait_for(drone.mission_raw.download_mission(), 120)
        diff = same_items(got, items)
        return not diff, diff or f"{time.monotonic() - t0:.1f} s"
    except MissionRawError as exc:
        return False, f"MAVSDK: {exc._result.result}"
    finally:
        drone._stop_mavsdk_server()


def run_mavsdk(port: int, grpc_port: int, items: list[MissionItem]) -> tuple[bool, str]:
    return asyncio.run(asyncio.wait_for(_mavsdk(port, grpc_port, items), 300.0))
