"""``Metadata``: a component's parameter metadata (``vehicle.metadata``), the way QGroundControl reads it.

``await vehicle.metadata.parameters(component=1)`` asks for COMPONENT_METADATA (MAV_CMD_REQUEST_MESSAGE 397; on a
refusal the older COMPONENT_INFORMATION, 395), downloads the general file it names over MAVLink FTP
(``link.ftp_client``), checks its CRC, finds the parameter file (metadata type 1), downloads and checks that, and
parses it (``link.component_metadata``). The result is a ``MetadataResult``: ``params`` (name -> ``ParamMeta``) or
None with ``reason`` (one line: the vehicle does not support the protocol, a NAK, no answer, a CRC mismatch, bad
xz or JSON). It never raises for what the vehicle sends and never hangs: every wait is bounded.

Cache: files whose CRC checked are kept as ``<crc32 hex>-<name>`` under ``$XDG_CACHE_HOME/astrl-gcs/metadata``
(``~/.cache`` without it); a later fetch with the same CRC reads the file from there instead of over FTP
(``cache_dir=None`` turns this off). A cached file is checked against its CRC again when read.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import time
from dataclasses import dataclass
from pathlib import Path

from gcs.client.commands import GCS_COMPID, GCS_SYSID, Commands, Send
from gcs.client.errors import CommandError, CommandTimeout, GcsError
from link.codec import Frame
from link.component_metadata import (
    TYPE_PARAMETER,
    MetadataError,
    ParamMeta,
    crc_matches,
    decode_file,
    mftp_path,
    parse_general,
    parse_parameters,
)
from link.dialect import mav
from link.ftp_client import FtpDone, FtpDownload, FtpFailed
from link.service import Output

#: s to wait for COMPONENT_METADATA after its REQUEST_MESSAGE was accepted
MESSAGE_WAIT_S = 3.0
#: s bound of one whole file download (the FTP client gives up sooner when nothing answers)
DOWNLOAD_BOUND_S = 120.0

_DEFAULT = object()


def default_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "astrl-gcs" / "metadata"


@dataclass(frozen=True)
class MetadataResult:
    """What a fetch found: ``params`` None with a ``reason`` when there is no usable metadata."""

    component: int
    params: dict[str, ParamMeta] | None
    reason: str = ""
    uri: str = ""
    from_cache: bool = False
    elapsed_s: float = 0.0
    ftp_bytes: int = 0  # bytes downloaded over FTP in this fetch


class _Unavailable(Exception):
    pass


class Metadata:
    """Fetch and parse parameter metadata (module docstring); ``attach(sysid)`` once the vehicle is found."""

    def __init__(self, send: Send, loop: asyncio.AbstractEventLoop, commands: Commands) -> None:
        self._send = send
        self._loop = loop
        self._commands = commands
        self.sysid = 0
        self._downloads: list[tuple[FtpDownload, asyncio.Future[bytes]]] = []
        self._messages: list[tuple[int, int, asyncio.Future[object]]] = []  # (msg id, compid, future)
        self._seq = 0
        self._lock = asyncio.Lock()

    def attach(self, target_system: int) -> None:
        self.sysid = target_system

    async def parameters(self, component: int | None = None, *,
                         cache_dir: Path | None | object = _DEFAULT) -> MetadataResult:
        """The parameter metadata of ``component`` (default the autopilot, 1). Never raises for the vehicle's
        answers; ``GcsError`` only when the connection closes meanwhile."""
        comp = mav.MAV_COMP_ID_AUTOPILOT1 if component is None else component
        cache = default_cache_dir() if cache_dir is _DEFAULT else cache_dir
        if not (cache is None or isinstance(cache, Path)):
            raise TypeError(f"cache_dir must be a Path or None, got {cache_dir!r}")
        started = time.monotonic()
        self._ftp_bytes, self._from_cache, uri = 0, True, ""
        async with self._lock:
            try:
                uri, crc = await self._general_uri(comp)
                general = await self._file(uri, crc, comp, cache, "general metadata")
                entry = next((t for t in parse_general(general) if t.type == TYPE_PARAMETER), None)
                if entry is None:
                    raise _Unavailable(f"the general metadata ({uri}) lists no parameter metadata (type 1)")
                params = parse_parameters(await self._file(entry.uri, entry.crc, comp, cache,
                                                           "parameter metadata"))
            except (_Unavailable, MetadataError) as exc:
                return MetadataResult(comp, None, str(exc), uri, False, time.monotonic() - started,
                                      self._ftp_bytes)
        return MetadataResult(comp, params, "", uri, self._from_cache, time.monotonic() - started, self._ftp_bytes)

    # ------------------------------------------------------------------ steps
    async def _general_uri(self, comp: int) -> tuple[str, int]:
        reasons = []
        for msg_id in (mav.MAVLINK_MSG_ID_COMPONENT_METADATA, mav.MAVLINK_MSG_ID_COMPONENT_INFORMATION):
            fut: asyncio.Future[object] = self._loop.create_future()
            entry = (msg_id, comp, fut)
            self._messages.append(entry)
            try:
                try:
                    await self._commands.command(mav.MAV_CMD_REQUEST_MESSAGE, float(msg_id), component=comp)
                except CommandTimeout:
                    raise _Unavailable(f"component {comp} did not answer REQUEST_MESSAGE {msg_id}") from None
                except CommandError as exc:
                    reasons.append(f"REQUEST_MESSAGE {msg_id}: {exc}")
                    continue
                try:
                    msg = await asyncio.wait_for(asyncio.shield(fut), MESSAGE_WAIT_S)
                except TimeoutError:
                    reasons.append(f"{msg_id} accepted but not sent within {MESSAGE_WAIT_S:g} s")
                    continue
            finally:
                self._messages.remove(entry)
            if msg_id == mav.MAVLINK_MSG_ID_COMPONENT_METADATA:
                return str(msg.uri), int(msg.file_crc)  # type: ignore[attr-defined]
            return str(msg.general_metadata_uri), int(msg.general_metadata_file_crc)  # type: ignore[attr-defined]
        raise _Unavailable(f"component {comp} does not serve COMPONENT_METADATA ({'; '.join(reasons)})")

    async def _file(self, uri: str, crc: int | None, comp: int, cache: Path | None, what: str) -> bytes:
        """The JSON of the file ``uri`` names, CRC checked: from the cache, or downloaded (then cached)."""
        path, comp_in_uri = mftp_path(uri)
        name = path.rsplit("/", 1)[-1]
        cached = cache / f"{crc:08x}-{name}" if cache is not None and crc is not None else None
        if cached is not None and cached.is_file():
            with contextlib.suppress(OSError, MetadataError):
                data = cached.read_bytes()
                if crc_matches(data, path, crc):
                    return decode_file(data, path)
        data = await self._download(path, comp if comp_in_uri is None else comp_in_uri)
        self._from_cache = False
        if not crc_matches(data, path, crc):
            raise MetadataError(f"{what} {uri}: CRC mismatch (the vehicle says {crc}, the file's bytes do not "
                                "match it)")
        text = decode_file(data, path)
        if cached is not None:
            with contextlib.suppress(OSError):
                cached.parent.mkdir(parents=True, exist_ok=True)
                tmp = cached.with_suffix(cached.suffix + ".tmp")
                tmp.write_bytes(data)
                tmp.replace(cached)
        return text

    async def _download(self, path: str, comp: int) -> bytes:
        self._seq = (self._seq + 1000) & 0xFFFF
        dl = FtpDownload(path, sysid=GCS_SYSID, compid=GCS_COMPID, target_system=self.sysid, target_component=comp,
                         seq=self._seq)
        fut: asyncio.Future[bytes] = self._loop.create_future()
        entry = (dl, fut)
        self._downloads.append(entry)
        try:
            self._run(dl, fut, dl.start(self._loop.time()))
            try:
                data = await asyncio.wait_for(asyncio.shield(fut), DOWNLOAD_BOUND_S)
            except TimeoutError:
                raise _Unavailable(f"{path}: not downloaded within {DOWNLOAD_BOUND_S:g} s") from None
        finally:
            self._downloads.remove(entry)
        self._ftp_bytes += len(data)
        return data

    # ------------------------------------------------------------------ driven by the Vehicle's tasks
    def handle(self, frame: Frame, now_s: float) -> None:
        for msg_id, comp, mfut in self._messages:
            if frame.msg_id == msg_id and frame.src_component == comp and not mfut.done():
                mfut.set_result(frame.msg)
        if frame.name == "FILE_TRANSFER_PROTOCOL":
            for dl, fut in list(self._downloads):
                self._run(dl, fut, dl.handle(frame, now_s))

    def poll(self, now_s: float) -> None:
        for dl, fut in list(self._downloads):
            self._run(dl, fut, dl.poll(now_s))

    def close(self, exc: GcsError) -> None:
        for _, fut in self._downloads:
            if not fut.done():
                fut.set_exception(exc)
        for _, _, mfut in self._messages:
            if not mfut.done():
                mfut.set_exception(exc)

    def _run(self, dl: FtpDownload, fut: asyncio.Future[bytes], out: Output) -> None:
        self._send(out)
        for ev in out.events:
            if fut.done():
                continue
            if isinstance(ev, FtpDone):
                fut.set_result(ev.data)
            elif isinstance(ev, FtpFailed):
                fut.set_exception(_Unavailable(ev.reason))
