"""How much of a recording was signed, and whether any frame failed verification (``/mavlink/raw``).

Each raw record says whether its frame was signed, its signature's link id, and, when the ground station had a key,
the live verdict of the signing policy (``gcs.recorder.writer``). :class:`SigningCounter` takes the records one at a
time as the file is read (``gcs.recorder.reader.read_filtered``'s sinks: nothing is kept in memory) and counts:

* per direction (``rx`` received, ``tx`` sent by the ground station): frames, signed frames, the link ids seen;
* ``live``: the verdicts recorded at receive time, by reason; only a recording made with a key has them, and one
  without says ``verified_live: false`` — its signatures were never checked, and the report never claims they were;
* ``offline`` (``gcs analyse --signing-key FILE``): every received frame checked again, in file order (the order the
  ground station processed them), by ``link.signing.SigningPolicy`` with the frame's log time as the clock, so a
  recording made with the same key gives the same verdicts as live, and one made without a key is checked now.

A record from a recording older than the signing fields has its ``signed`` flag and link id read from its bytes.
"""

from __future__ import annotations

import base64
import binascii
from dataclasses import dataclass
from typing import Any

import orjson

from link.errors import LocalProtocolError
from link.signing import IFLAG_SIGNED, REASONS, SIGNATURE_LEN, SigningPolicy
from link.signing_session import key_id

ACCEPTED = frozenset({"ok", "unsigned_allowed"})


def _direction() -> dict[str, Any]:
    return {"frames": 0, "signed": 0, "link_ids": set()}


class SigningCounter:
    """Counts the ``/mavlink/raw`` records handed to :meth:`add` (see the module docstring); ``key``: also check
    every received frame offline with it."""

    def __init__(self, key: bytes | None = None) -> None:
        self.key = key
        self.reset()

    def reset(self) -> None:
        """Forget everything counted (the reader starts the file again)."""
        self.dirs: dict[str, dict[str, Any]] = {"rx": _direction(), "tx": _direction()}
        self.live: dict[str, int] = {}
        self.offline: dict[str, int] = {}
        self.skipped = 0  # records that are not raw-frame JSON
        self._policy = None if self.key is None else SigningPolicy(self.key)

    def add(self, log_time_ns: int, data: bytes) -> None:
        try:
            obj = orjson.loads(data)
            d = self.dirs[obj["dir"]]
        except (orjson.JSONDecodeError, KeyError, TypeError):
            self.skipped += 1
            return
        signed, link_id, frame = obj.get("signed"), obj.get("link_id"), None
        if not isinstance(signed, bool) or (self._policy is not None and obj["dir"] == "rx"):
            try:
                frame = base64.b64decode(obj["b64"], validate=True)
            except (KeyError, TypeError, ValueError, binascii.Error):
                self.skipped += 1
                return
            if not isinstance(signed, bool):  # a recording older than the signing fields
                signed = len(frame) >= 3 and frame[0] == 0xFD and bool(frame[2] & IFLAG_SIGNED)
                link_id = frame[-SIGNATURE_LEN] if signed and len(frame) > SIGNATURE_LEN else None
        d["frames"] += 1
        if signed:
            d["signed"] += 1
            if isinstance(link_id, int):
                d["link_ids"].add(link_id)
        if obj["dir"] != "rx":
            return
        verdict = obj.get("verdict")
        if verdict in REASONS:
            self.live[verdict] = self.live.get(verdict, 0) + 1
        if self._policy is not None and frame is not None:
            try:
                reason = self._policy.check(frame, None, log_time_ns / 1e9).reason
            except LocalProtocolError:  # not a MAVLink frame at all
                reason = "bad_signature" if signed else "unsigned"
            self.offline[reason] = self.offline.get(reason, 0) + 1

    def report(self) -> SigningReport:
        def side(d: dict[str, Any]) -> dict[str, Any]:
            n = d["frames"]
            return {"frames": n, "signed": d["signed"], "unsigned": n - d["signed"],
                    "signed_fraction": d["signed"] / n if n else None, "link_ids": sorted(d["link_ids"])}

        def verdicts(counts: dict[str, int]) -> dict[str, Any]:
            full = {r: counts.get(r, 0) for r in REASONS}
            return {"frames": sum(full.values()), "verdicts": full,
                    "failed": sum(n for r, n in full.items() if r not in ACCEPTED)}

        live = verdicts(self.live) if self.live else None
        offline = None
        if self.key is not None:
            offline = {"key_id": key_id(self.key), **verdicts(self.offline)}
        return SigningReport(rx=side(self.dirs["rx"]), tx=side(self.dirs["tx"]), live=live, offline=offline,
                             skipped=self.skipped)


@dataclass(frozen=True)
class SigningReport:
    """The ``signing`` object of ``gcs analyse``'s JSON (README "gcs analyse")."""

    rx: dict[str, Any]
    tx: dict[str, Any]
    live: dict[str, Any] | None  # None: recorded without a key, the signatures were not checked live
    offline: dict[str, Any] | None  # None: no --signing-key
    skipped: int = 0

    @property
    def verified(self) -> bool:
        return self.live is not None or self.offline is not None

    @property
    def any_failed(self) -> bool | None:
        """True if a check (live or offline) refused a received frame, False if none did, None if none was made."""
        if not self.verified:
            return None
        return any(v is not None and v["failed"] > 0 for v in (self.live, self.offline))

    def to_dict(self) -> dict[str, Any]:
        return {"rx": self.rx, "tx": self.tx, "verified_live": self.live is not None, "live": self.live,
                "offline": self.offline, "any_failed": self.any_failed, "skipped": self.skipped}


def _pct(side: dict[str, Any]) -> str:
    f = side["signed_fraction"]
    ids = f" (link id {', '.join(str(i) for i in side['link_ids'])})" if side["link_ids"] else ""
    return "no frames" if f is None else f"{side['frames']:,} frames, {100 * f:.1f} % signed{ids}"


def _verdict_text(v: dict[str, Any]) -> str:
    refused = ", ".join(f"{n:,} {r}" for r, n in v["verdicts"].items() if n and r not in ACCEPTED)
    ok = v["verdicts"]["ok"]
    allowed = v["verdicts"]["unsigned_allowed"]
    text = f"{ok:,} ok" + (f", {allowed:,} unsigned but allowed" if allowed else "")
    return text + (f"; FAILED {v['failed']:,}: {refused}" if v["failed"] else "; none failed")


def render_signing(r: SigningReport) -> list[str]:
    """The text report's signing lines."""
    lines = [f"signing: received {_pct(r.rx)}; sent {_pct(r.tx)}"]
    if r.live is not None:
        lines.append(f"  verified live (the ground station had a key): {_verdict_text(r.live)}")
    else:
        lines.append("  not verified live: recorded without a key, the signatures were not checked"
                     + ("" if r.offline is not None else " (gcs analyse --signing-key FILE checks them)"))
    if r.offline is not None:
        lines.append(f"  verified offline with key {r.offline['key_id']}: {_verdict_text(r.offline)}")
    return lines
