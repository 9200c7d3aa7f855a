"""A recording turned into numpy columns once, on the vehicle's time base (docs/architecture.md, "Hover
score").

Vehicle time: t = seconds since the first LOCAL_POSITION_NED sample of the file, from its ``time_boot_ms``.
Messages with ``time_usec`` (WIND_COV, DEBUG_FLOAT_ARRAY) carry the same vehicle boot clock in µs
(``sim_vehicle/vehicle/telemetry.py``: both are the simulation time), so t = time_usec/1e6 − t0. Messages
without a vehicle timestamp (HEARTBEAT, MISSION_CURRENT, events) are placed on that time base through their
log (receive) time, interpolated between the position samples' log times and clamped to the position record.

Only the topics the analysis needs are decoded: the received ``/mavlink/<NAME>`` topics (not
``/mavlink/raw``), ``/gcs/events`` and the uploaded mission (``/gcs/tx/MISSION_ITEM_INT``, ``MISSION_COUNT``).
``/mavlink/raw`` is counted as it is read, never kept: how much was signed and the verdicts (``gcs.analysis.signing``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

import numpy as np

from gcs.analysis.clock import RESTART_BACK_MS, clock_segments
from gcs.analysis.errors import NoPositionError
from gcs.analysis.signing import SigningCounter, SigningReport
from gcs.analysis.validate import clean_topics
from gcs.recorder.reader import TopicMessages, Wrap, columns, read_filtered
from gcs.recorder.writer import EVENTS_TOPIC, RAW_TOPIC, RX_PREFIX, TX_PREFIX
from link import frames
from link.profile import CTL_ARRAY_NAME

__all__ = ["RESTART_BACK_MS", "Flight", "load_flight"]

LPOS_TOPIC = RX_PREFIX + "LOCAL_POSITION_NED"
TX_TOPICS = frozenset({TX_PREFIX + "MISSION_ITEM_INT", TX_PREFIX + "MISSION_COUNT"})


def needed_topic(topic: str) -> bool:
    """True for the topics the analysis decodes (received MAVLink, events, the uploaded mission)."""
    if topic.startswith(RX_PREFIX):
        return topic != RAW_TOPIC
    return topic == EVENTS_TOPIC or topic in TX_TOPICS


@dataclass(frozen=True)
class Flight:
    """One recording's columns on the vehicle time base.

    Attributes:
        path: the file as given.
        recovered, messages, bytes_read, file_bytes: see ``gcs.recorder.reader.Recording``.
        topics: decoded messages of the needed topics, ``{topic: [(log_time_ns, publish_time_ns, obj)]}``.
        source: (sysid, compid) of the vehicle (the sender of the first LOCAL_POSITION_NED).
        t0_boot_s: the first position sample's ``time_boot_ms``, s (vehicle boot clock).
        pos_t_s: vehicle time of each position sample, s, shape (S,).
        pos_log_ns: log (receive) time of each position sample, Unix ns, shape (S,).
        pos_enu_m: positions, ENU m (e = y, n = x, u = −z of LOCAL_POSITION_NED), shape (S, 3).
        clock_restarts: how often the vehicle's ``time_boot_ms`` restarted in receive order (a reboot, a
            restarted simulator: a sustained restart, ``gcs.analysis.clock``). Then only what was received after
            the last restart is kept of the vehicle's messages (``/mavlink/*``; events and the uploaded mission
            stay whole).
        restart_log_ns: log time of the first position sample after the last restart (None without one).
        rx_order: ``{topic: int64 array}`` aligned with ``topics``: each message's place in the file, i.e. the
            receive order across topics (``gcs.recorder.reader.Recording.order``).
        skipped: ``{topic: messages left out}``: undecodable or malformed messages (``gcs.analysis.validate``).
        bogus_timestamps: position samples dropped for a bogus ``time_boot_ms`` (one sample off the clock).
        signing: what ``/mavlink/raw`` says of signing (``gcs.analysis.signing``; the whole file, before any cut
            at a clock restart).
    """

    path: str
    recovered: bool
    messages: int
    bytes_read: int
    file_bytes: int
    topics: dict[str, TopicMessages]
    source: tuple[int, int]
    t0_boot_s: float
    pos_t_s: np.ndarray
    pos_log_ns: np.ndarray
    pos_enu_m: np.ndarray
    clock_restarts: int = 0
    restart_log_ns: int | None = None
    rx_order: dict[str, np.ndarray] = field(default_factory=dict)
    skipped: dict[str, int] = field(default_factory=dict)
    bogus_timestamps: int = 0
    signing: SigningReport | None = None
    _cache: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def vehicle_messages(self, name: str) -> TopicMessages:
        """Received ``name`` messages (e.g. ``"HEARTBEAT"``) from the vehicle's (sysid, compid) only."""
        key = "msgs:" + name
        if key not in self._cache:
            sysid, compid = self.source
            self._cache[key] = [m for m in self.topics.get(RX_PREFIX + name, ())
                                if m[2].get("_sysid") == sysid and m[2].get("_compid") == compid]
        return self._cache[key]

    def system_messages(self, name: str) -> TopicMessages:
        """Received ``name`` messages from any component of the vehicle's system (e.g. WIND_COV from the HIL
        bridge, compid 25, beside the autopilot's compid 1)."""
        key = "sys:" + name
        if key not in self._cache:
            sysid = self.source[0]
            self._cache[key] = [m for m in self.topics.get(RX_PREFIX + name, ()) if m[2].get("_sysid") == sysid]
        return self._cache[key]

    def to_vehicle_time(self, log_ns: np.ndarray | list[int]) -> np.ndarray:
        """Log (receive) times, Unix ns -> vehicle time, s (interpolated on the position samples, clamped)."""
        x = np.asarray(log_ns, dtype=np.int64)
        if self.pos_log_ns.size == 1:
            return np.zeros(x.shape)
        ref = self.pos_log_ns[0]
        return np.interp((x - ref).astype(float), (self.pos_log_ns - ref).astype(float), self.pos_t_s)

    @property
    def span_s(self) -> tuple[float, float]:
        """(first, last) position sample, vehicle s."""
        return float(self.pos_t_s[0]), float(self.pos_t_s[-1])


def load_flight(path: str | PathLike[str], *, wrap: Wrap | None = None, signing_key: bytes | None = None) -> Flight:
    """Read a recording (finished or truncated) into a :class:`Flight`; ``signing_key``: also verify every received
    frame's signature offline (``gcs.analysis.signing``).

    Raises:
        gcs.recorder.reader.RecordingReadError: not an MCAP file. OSError: cannot be opened.
        NoPositionError: no LOCAL_POSITION_NED sample.
    """
    sig = SigningCounter(signing_key)
    rec = read_filtered(path, topics=needed_topic, wrap=wrap, sinks={RAW_TOPIC: sig.add}, reset=sig.reset)
    topics, order, skipped = clean_topics(rec.topics, rec.order)
    for topic, n in rec.skipped.items():
        skipped[topic] = skipped.get(topic, 0) + n
    lpos = topics.get(LPOS_TOPIC, [])
    if not lpos:
        bad = f"; {skipped[LPOS_TOPIC]} malformed ones skipped" if LPOS_TOPIC in skipped else ""
        raise NoPositionError(f"{path}: no position data (no LOCAL_POSITION_NED messages{bad})")
    source = (lpos[0][2]["_sysid"], lpos[0][2]["_compid"])
    lpos_order = order[LPOS_TOPIC]
    rank = np.argsort(lpos_order, kind="stable")  # receive order, not log time: a clock step must not reorder
    mine = [k for k in rank.tolist() if (lpos[k][2]["_sysid"], lpos[k][2]["_compid"]) == source]
    boot_ms = np.array([float(lpos[k][2]["time_boot_ms"]) for k in mine])
    seg = clock_segments(boot_ms)
    restarts, cut_ns = len(seg.restarts), None
    keep = ~seg.bogus
    if seg.restarts:  # the vehicle's clock restarted (a reboot, a new simulator): keep what follows the last one
        first = seg.restarts[-1]
        cut_order, cut_ns = int(lpos_order[mine[first]]), int(lpos[mine[first]][0])
        keep[:first] = False
        topics, order = _after(topics, order, cut_order)
    picked = [lpos[mine[j]] for j in np.flatnonzero(keep).tolist()]
    c = columns(picked, ["time_boot_ms", "log_time_ns", "x", "y", "z"])
    t_boot = c["time_boot_ms"].astype(float) / 1000.0
    order_t = np.argsort(t_boot, kind="stable")
    pos = frames.ned_to_enu(np.stack([c["x"], c["y"], c["z"]], axis=1).astype(float))[order_t]
    return Flight(path=str(path), recovered=rec.recovered, messages=rec.messages, bytes_read=rec.bytes_read,
                  file_bytes=rec.file_bytes, topics=topics, source=source, t0_boot_s=float(t_boot[order_t[0]]),
                  pos_t_s=t_boot[order_t] - t_boot[order_t[0]], pos_log_ns=c["log_time_ns"][order_t], pos_enu_m=pos,
                  clock_restarts=restarts, restart_log_ns=cut_ns, rx_order=order, skipped=skipped,
                  bogus_timestamps=int(np.count_nonzero(seg.bogus)), signing=sig.report())


def _after(topics: dict[str, TopicMessages], order: dict[str, np.ndarray], cut: int,
           ) -> tuple[dict[str, TopicMessages], dict[str, np.ndarray]]:
    """The received topics' messages from file place ``cut`` on (the others whole)."""
    out, out_order = dict(topics), dict(order)
    for k, msgs in topics.items():
        if k.startswith(RX_PREFIX) and k in order:
            keep = order[k] >= cut
            out[k] = [m for m, ok in zip(msgs, keep.tolist(), strict=True) if ok]
            out_order[k] = order[k][keep]
            if not out[k]:
                del out[k], out_order[k]
    return out, out_order


def wind_columns(flight: Flight) -> tuple[np.ndarray, np.ndarray] | None:
    """WIND_COV sample times (vehicle s) and horizontal speeds hypot(wind_x, wind_y) (m/s), or None."""
    msgs = flight.system_messages("WIND_COV")  # whichever component knows the wind (docs/architecture.md)
    if not msgs:
        return None
    c = columns(msgs, ["time_usec", "wind_x", "wind_y"])
    t_s = c["time_usec"].astype(float) / 1e6 - flight.t0_boot_s
    return t_s, np.hypot(c["wind_x"].astype(float), c["wind_y"].astype(float))


def attitude_enu(flight: Flight) -> tuple[np.ndarray, np.ndarray] | None:
    """ATTITUDE on the vehicle time base: (t_s (A,), [roll, pitch, yaw] ENU/FLU rad (A, 3)), or None.

    NED/FRD -> ENU/FLU as ``link.frames.euler_ned_to_enu``: (φ, θ, ψ)_ENU = (φ, −θ, π/2 − ψ), yaw wrapped.
    """
    msgs = flight.vehicle_messages("ATTITUDE")
    if not msgs:
        return None
    c = columns(msgs, ["time_boot_ms", "roll", "pitch", "yaw"])
    yaw = np.mod(math.pi / 2 - c["yaw"].astype(float) + math.pi, 2 * math.pi) - math.pi
    rpy = np.stack([c["roll"].astype(float), -c["pitch"].astype(float), yaw], axis=1)
    return c["time_boot_ms"].astype(float) / 1000.0 - flight.t0_boot_s, rpy


def ctl_columns(flight: Flight) -> tuple[np.ndarray, np.ndarray] | None:
    """DEBUG_FLOAT_ARRAY named ``CTL``: (t_s (C,), values (C, 58)) on the vehicle time base, or None.
    Layout in the README (U1..U4, σ, e, ė, L, w per channel x y z roll pitch yaw, φ_d θ_d ψ_d, law)."""
    if "ctl" in flight._cache:  # decoded once: the controller, the law segments and the figures all read it
        cached: tuple[np.ndarray, np.ndarray] | None = flight._cache["ctl"]
        return cached
    msgs = [m for m in flight.vehicle_messages("DEBUG_FLOAT_ARRAY") if m[2].get("name") == CTL_ARRAY_NAME]
    out = None
    if msgs:
        c = columns(msgs, ["time_usec", "data"])
        out = (c["time_usec"].astype(float) / 1e6 - flight.t0_boot_s, c["data"].astype(float))
    flight._cache["ctl"] = out
    return out
