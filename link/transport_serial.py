"""Serial transport: ``serial://<device>:<baud>``, e.g. ``serial:///dev/ttyUSB0:57600`` (POSIX).

pyserial opens and configures the device (raw 8N1 at the baud rate); the event loop then reads its
file descriptor with ``loop.add_reader`` and writes it non-blocking, buffering what the driver does
not take at once (``loop.add_writer``). A byte stream (``datagram = False``); recv() reports the
device path as the peer and the ``address`` of send() is ignored. If the device goes away (EOF or a
read error) recv() raises TransportError.
"""

from __future__ import annotations

import asyncio
import logging
import os

import serial

from link.errors import TransportError
from link.transport import Transport

logger = logging.getLogger(__name__)

MAX_WRITE_BUFFER = 1 << 16  #: bytes waiting for the device before new sends are dropped
_READ_SIZE = 4096


class SerialTransport(Transport):
    """``serial://<device>:<baud>`` over pyserial, driven by the asyncio event loop."""

    datagram = False

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self._serial: serial.Serial | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._fd = -1
        self._pending = bytearray()  # written bytes the device has not accepted yet

    async def start(self) -> None:
        if self._serial is not None:
            raise TransportError(f"{self.url}: already started")
        device, baud = self.endpoint.device, self.endpoint.baud
        try:
            self._serial = serial.Serial(port=device, baudrate=baud, timeout=0, write_timeout=0)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise TransportError(f"{self.url}: cannot open {device} at {baud} baud: {exc}") from exc
        self._fd = self._serial.fileno()
        os.set_blocking(self._fd, False)
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(self._fd, self._on_readable)
        logger.info("%s: opened %s at %d baud", self.url, device, baud)

    def _on_readable(self) -> None:
        try:
            data = os.read(self._fd, _READ_SIZE)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            self._fail(f"read error: {exc}")
            return
        if not data:
            self._fail("device closed (EOF)")
            return
        self._deliver(data, self.endpoint.device)

    def _fail(self, reason: str) -> None:
        logger.error("%s: %s", self.url, reason)
        self._stop(reason)
        self._release()

    def send(self, data: bytes, address: object | None = None) -> None:
        if self._serial is None or self._stopped is not None:
            self._count_send_error("not open")
        elif self._pending:
            if len(self._pending) + len(data) > MAX_WRITE_BUFFER:
                self._count_send_error("device not keeping up (write buffer full)")
            else:
                self._pending += data
        else:
            self._pending += data
            self._flush()

    def _flush(self) -> None:
        """Write what the device takes now; wait for writability for the rest."""
        try:
            written = os.write(self._fd, self._pending)
        except (BlockingIOError, InterruptedError):
            written = 0
        except OSError as exc:
            self._count_send_error(f"write error: {exc}")
            self._pending.clear()
            written = 0
        del self._pending[:written]
        assert self._loop is not None
        if self._pending:
            self._loop.add_writer(self._fd, self._flush)
        else:
            self._loop.remove_writer(self._fd)

    @property
    def local_address(self) -> tuple[str, int] | None:
        return None

    def _release(self) -> None:
        if self._loop is not None and self._fd >= 0:
            self._loop.remove_reader(self._fd)
            self._loop.remove_writer(self._fd)
        self._fd = -1
        self._pending.clear()
        if self._serial is not None:
            try:
                self._serial.close()
            except (serial.SerialException, OSError) as exc:
                logger.warning("%s: error closing the device: %s", self.url, exc)

    async def close(self) -> None:
        self._stop("closed")
        self._release()
