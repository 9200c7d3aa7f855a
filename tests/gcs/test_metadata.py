"""gcs.client.metadata in-process: our vehicle (``sim_vehicle.vehicle.core.Vehicle``, sans-IO) and scripted bad
servers behind the in-memory transport of tests/gcs/test_client_services.py. No sockets, no processes; every wait
is bounded."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from gcs.client import Vehicle
from link.codec import Codec
from link.command import CommandServer
from link.component_metadata import (
    GENERAL_PATH,
    MFTP,
    PARAMETER_PATH,
    TYPE_PARAMETER,
    MetadataType,
    compress,
    crc32,
    general_json,
    parameters_json,
)
from link.dialect import mav
from link.ftp import FtpResponder
from link.metadata_server import spec_meta
from link.params import INT32, ParamSpec
from sim_vehicle.vehicle.core import Vehicle as SimVehicle
from sim_vehicle.vehicle.core import VehicleConfig
from tests.gcs.test_client_services import Autopilot, connected

BOUND_S = 60.0


class Responder:
    """Feeds what the client sends to ``handle(raw) -> [replies]``; drops reply datagram k when ``drop(k)``."""

    def __init__(self, ap: Autopilot, handle: Callable[[bytes], list[bytes]],
                 drop: Callable[[int], bool] = lambda k: False) -> None:
        self.ap, self.handle, self.drop = ap, handle, drop
        self.replies = 0
        self.dropped = 0

    async def run(self) -> None:
        t = self.ap.transport
        while True:
            new, self.ap.read = t.sent[self.ap.read:], len(t.sent)
            for raw in new:
                for reply in self.handle(raw):
                    k, self.replies = self.replies, self.replies + 1
                    if self.drop(k):
                        self.dropped += 1
                    else:
                        t._deliver(reply, ("127.0.0.1", 14540))
            await asyncio.sleep(0.002)


async def _with(handle: Callable[[bytes], list[bytes]], body: Callable[[Vehicle, Responder], object],
                drop: Callable[[int], bool] = lambda k: False) -> None:
    v, ap, _ = await connected(wind_compid=None)
    v._tasks.append(asyncio.create_task(v._timer_loop()))  # the polls drive the FTP client's re-sends
    r = Responder(ap, handle, drop)
    task = asyncio.create_task(r.run())
    try:
        await asyncio.wait_for(body(v, r), BOUND_S)  # type: ignore[arg-type]
    finally:
        task.cancel()
        await v.close()


def _sim() -> tuple[SimVehicle, Callable[[bytes], list[bytes]]]:
    sim = SimVehicle(VehicleConfig(law="pid"))
    return sim, lambda raw: sim.receive(raw, time.monotonic())


def test_our_vehicle_metadata_every_parameter_described_law_enum_and_defaults() -> None:
    sim, handle = _sim()

    async def body(v: Vehicle, r: Responder) -> None:
        res = await v.metadata.parameters(cache_dir=None)
        assert res.reason == "" and res.params is not None and not res.from_cache
        assert set(res.params) == set(sim.params.names)
        assert all(m.short_desc for m in res.params.values())
        law = res.params["CTL_LAW"]
        assert law.type == "Int32" and law.values == ((0.0, "CSMC"), (1.0, "TSTA"), (2.0, "ASTRL"), (3.0, "PID"))
        assert law.default == 3  # the --law the vehicle started with
        alt = res.params["MIS_TAKEOFF_ALT"]
        assert (alt.units, alt.min, alt.max, alt.default, alt.type) == ("m", 0.3, 100.0, 2.5, "Float")
        assert res.params["CSMC_C_X"].units == "1/s"
        assert res.uri == MFTP + GENERAL_PATH and res.ftp_bytes == len(sim.metadata.files[GENERAL_PATH]) + len(
            sim.metadata.files[PARAMETER_PATH])

    asyncio.run(_with(handle, body))


def test_download_completes_under_loss_of_every_fourth_reply() -> None:
    sim, handle = _sim()

    async def body(v: Vehicle, r: Responder) -> None:
        res = await v.metadata.parameters(cache_dir=None)
        assert res.reason == "" and res.params is not None and len(res.params) == sim.params.count
        assert r.dropped >= 3  # frames were lost, and fetched again

    asyncio.run(_with(handle, body, drop=lambda k: k % 4 == 3))


def test_cache_by_crc_second_fetch_without_ftp(tmp_path: Path) -> None:
    sim, handle = _sim()

    async def body(v: Vehicle, r: Responder) -> None:
        first = await v.metadata.parameters(cache_dir=tmp_path)
        assert first.params is not None and not first.from_cache and first.ftp_bytes > 0
        names = {p.name for p in tmp_path.iterdir()}
        params_file = f"{sim.metadata.parameters_crc:08x}-parameters.json.xz"
        assert names == {f"{sim.metadata.general_crc:08x}-component_general.json.xz", params_file}
        second = await v.metadata.parameters(cache_dir=tmp_path)
        assert second.params == first.params and second.from_cache and second.ftp_bytes == 0
        # a cached file that no longer matches its CRC is not used: downloaded again
        (tmp_path / params_file).write_bytes(b"spoiled")
        third = await v.metadata.parameters(cache_dir=tmp_path)
        assert third.params == first.params and not third.from_cache and third.ftp_bytes > 0

    asyncio.run(_with(handle, body))


def test_the_bridge_serves_its_wind_parameters_metadata() -> None:
    from sim_vehicle.hil.simulator.bridge import BRIDGE_COMPID, Bridge, BridgeConfig

    bridge = Bridge(BridgeConfig())

    def handle(raw: bytes) -> list[bytes]:
        return list(bridge.receive_gcs(raw, time.monotonic()).to_gcs)

    async def body(v: Vehicle, r: Responder) -> None:
        res = await v.metadata.parameters(component=BRIDGE_COMPID, cache_dir=None)
        assert res.params is not None, res.reason
        assert sorted(res.params) == ["SIM_WIND_DIR", "SIM_WIND_SPD", "SIM_WIND_TURB"]
        assert res.params["SIM_WIND_SPD"].units == "m/s"

    asyncio.run(_with(handle, body))


# ------------------------------------------------------------------ servers that get it wrong

class BadServer:
    """Answers REQUEST_MESSAGE 397 with ``crc`` for the general file and serves ``files`` over FTP;
    ``supports`` False: REQUEST_MESSAGE is UNSUPPORTED; ``silent``: nothing is answered at all."""

    def __init__(self, files: dict[str, bytes], crc: int, *, supports: bool = True, silent: bool = False) -> None:
        self.rx, self.tx = Codec(sysid=1, compid=1), Codec(sysid=1, compid=1)
        self.commands = CommandServer(sysid=1, compid=1)
        self.ftp = FtpResponder(sysid=1, compid=1, files=files)
        self.crc, self.supports, self.silent = crc, supports, silent

    def __call__(self, raw: bytes) -> list[bytes]:
        out = []
        for f in self.rx.decode_datagram(raw):
            if self.silent:
                continue
            if f.name == "COMMAND_LONG":
                res = self.commands.handle(f, 0.0)
                for req in res.events:
                    ok = self.supports and int(req.params[0]) == mav.MAVLINK_MSG_ID_COMPONENT_METADATA
                    out += self.commands.ack(req, mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_UNSUPPORTED,
                                             0.0).messages
                    if ok:
                        out.append(mav.MAVLink_component_metadata_message(0, self.crc,
                                                                          (MFTP + GENERAL_PATH).encode()))
            out += self.ftp.handle(f, 0.0).messages
        return [self.tx.encode(m) for m in out]


def _files(params_file: bytes, params_crc: int | None = None) -> tuple[dict[str, bytes], int]:
    general = general_json([MetadataType(TYPE_PARAMETER, MFTP + PARAMETER_PATH,
                                         crc32(params_file) if params_crc is None else params_crc)])
    return {GENERAL_PATH: compress(general), PARAMETER_PATH: params_file}, crc32(general)


GOOD = parameters_json([spec_meta(ParamSpec("A_B", 1, INT32, 0, 3, "a b", values=((0, "X"), (1, "Y"))))])
BAD_CASES = {
    "bad JSON": (_files(compress(b'{"version": 1, "parameters": [')), "not valid JSON"),
    "not the schema": (_files(compress(b'{"version": 1, "params": []}')), "no parameters list"),
    "bad xz": (_files(b"this is not xz at all"), "not a valid xz file"),
    "truncated": (_files(compress(GOOD)[:-20]), "xz"),
    "wrong CRC": (_files(compress(GOOD), params_crc=12345), "CRC mismatch"),
    "FTP NAK": (({GENERAL_PATH: _files(compress(GOOD))[0][GENERAL_PATH]}, _files(compress(GOOD))[1]),
                "NAK FileNotFound"),
}


@pytest.mark.parametrize("case", BAD_CASES, ids=BAD_CASES)
def test_malformed_metadata_gives_none_and_one_clear_reason(case: str) -> None:
    (files, crc), words = BAD_CASES[case]

    async def body(v: Vehicle, r: Responder) -> None:
        res = await v.metadata.parameters(cache_dir=None)
        assert res.params is None and words in res.reason and "\n" not in res.reason
        again = await v.metadata.parameters(cache_dir=None)  # nothing left stuck: the same answer again
        assert again.params is None and again.reason == res.reason

    asyncio.run(_with(BadServer(files, crc), body))


def test_a_good_file_from_the_same_scripted_server_parses() -> None:
    files, crc = _files(compress(GOOD))

    async def body(v: Vehicle, r: Responder) -> None:
        res = await v.metadata.parameters(cache_dir=None)
        assert res.params is not None and res.params["A_B"].values == ((0.0, "X"), (1.0, "Y"))

    asyncio.run(_with(BadServer(files, crc), body))


def test_general_file_crc_mismatch_is_reported() -> None:
    files, crc = _files(compress(GOOD))

    async def body(v: Vehicle, r: Responder) -> None:
        res = await v.metadata.parameters(cache_dir=None)
        assert res.params is None and "general metadata" in res.reason and "CRC mismatch" in res.reason

    asyncio.run(_with(BadServer(files, crc ^ 1), body))


def test_a_vehicle_without_component_metadata_gives_none_with_the_reason() -> None:
    async def body(v: Vehicle, r: Responder) -> None:
        res = await v.metadata.parameters(cache_dir=None)
        assert res.params is None and "does not serve COMPONENT_METADATA" in res.reason
        assert "UNSUPPORTED" in res.reason

    asyncio.run(_with(BadServer({}, 0, supports=False), body))


@pytest.mark.slow
def test_a_silent_vehicle_gives_none_within_the_bound() -> None:
    async def body(v: Vehicle, r: Responder) -> None:
        res = await v.metadata.parameters(cache_dir=None)
        assert res.params is None and "did not answer" in res.reason

    asyncio.run(_with(BadServer({}, 0, silent=True), body))


def test_the_recorder_keeps_the_added_messages_under_their_schemas() -> None:
    """COMPONENT_METADATA / COMPONENT_INFORMATION (added to the dialect by link.dialect) record like any message."""
    jsonschema = pytest.importorskip("jsonschema")
    from gcs.recorder.schemas import message_schema, message_to_dict

    tx, rx = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    for msg in (mav.MAVLink_component_metadata_message(5, 123, b"mftp://etc/x.json.xz"),
                mav.MAVLink_component_information_message(5, 1, b"mftp://etc/x.json.xz", 0, b"")):
        (f,) = rx.decode(tx.encode(msg))
        obj = message_to_dict(f.msg, 1, 1, f.seq)
        jsonschema.validate(obj, message_schema(type(f.msg)))
        assert "mftp://etc/x.json.xz" in obj.values()
