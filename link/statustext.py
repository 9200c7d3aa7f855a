"""STATUSTEXT longer than one message's 50 characters: MAVLink 2 chunks, as PX4 sends them.

A text of at most 50 bytes goes out as one STATUSTEXT with ``id`` 0. A longer one goes out as chunks of 50
bytes sharing a non-zero ``id``, numbered by ``chunk_seq`` from 0; the last chunk is shorter than 50 bytes
(an empty one follows a text whose length is a multiple of 50), which is how a receiver knows the text is
complete. MAVProxy and QGroundControl join them; ``StatusTextJoiner`` does it for us. Pure: no I/O.
"""

from __future__ import annotations

from link.dialect import MAVLinkMessage, mav

TEXT_LEN = 50  # bytes of text in one STATUSTEXT


def statustext_messages(severity: int, text: str, chunk_id: int) -> list[MAVLinkMessage]:
    """``text`` as STATUSTEXT messages; ``chunk_id`` (1..65535) names the chunks of a long text."""
    data = text.encode()
    if len(data) <= TEXT_LEN:
        return [mav.MAVLink_statustext_message(severity, data, 0, 0)]
    # receivers decode each chunk on its own: a character split across two would be lost, so a long text
    # goes as ASCII ("±" as "+/-", anything else non-ASCII as "?")
    data = text.replace("±", "+/-").encode("ascii", errors="replace")
    if not 1 <= chunk_id <= 0xFFFF:
        raise ValueError(f"a chunked STATUSTEXT needs an id in 1..65535, got {chunk_id}")
    chunks = [data[i:i + TEXT_LEN] for i in range(0, len(data), TEXT_LEN)]
    if len(chunks[-1]) == TEXT_LEN:
        chunks.append(b"")
    if len(chunks) > 256:
        chunks = chunks[:256]  # chunk_seq is one byte: the rest is dropped
    return [mav.MAVLink_statustext_message(severity, c, chunk_id, k) for k, c in enumerate(chunks)]


class StatusTextIds:
    """The sender's chunk ids: 1, 2, ... 65535, 1, ..."""

    def __init__(self) -> None:
        self._last = 0

    def next(self) -> int:
        self._last = self._last % 0xFFFF + 1
        return self._last


def _text(msg: MAVLinkMessage) -> str:
    raw = msg.text
    return (raw.decode(errors="replace") if isinstance(raw, bytes) else str(raw)).rstrip("\x00")


class StatusTextJoiner:
    """Joins chunked STATUSTEXT per sender and id: ``feed(msg, source)`` returns the whole text when it is
    complete (a single STATUSTEXT at once), else None. A chunk lost on the way leaves ``" ... "`` in its place
    when a later one completes the text; at most ``max_pending`` texts wait at a time (the oldest goes)."""

    def __init__(self, max_pending: int = 16) -> None:
        self.max_pending = max_pending
        self._pending: dict[tuple[object, int], dict[int, str]] = {}

    def feed(self, msg: MAVLinkMessage, source: object = None) -> str | None:
        text, chunk_id = _text(msg), int(getattr(msg, "id", 0) or 0)
        if chunk_id == 0:
            return text
        key = (source, chunk_id)
        chunks = self._pending.setdefault(key, {})
        seq = int(getattr(msg, "chunk_seq", 0) or 0)
        chunks[seq] = text
        if len(msg.text.rstrip(b"\x00") if isinstance(msg.text, bytes) else text.encode()) >= TEXT_LEN:
            if len(self._pending) > self.max_pending:
                del self._pending[next(iter(self._pending))]
            return None
        del self._pending[key]
        return "".join(chunks.get(k, " ... ") for k in range(seq + 1))
