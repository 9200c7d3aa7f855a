"""Link quality from the received topics: loss per source (sysid, compid), the rate of each message type,
and silences.

Times here are log (receive) times, the ground station's wall clock, because the link lives there; gap
starts are also given on the vehicle time base. Loss per source: the received messages of all
``/mavlink/<NAME>`` topics from that source in receive order as recorded (their place in the file, not their
log times, which may be equal or step back), counted by ``link.loss.LossCounter``: sequence numbers plus the
time between frames against the source's measured send rate, so a burst longer than the 8-bit sequence
still counts whole; runs of consecutive losses are bursts. The time is the sender's own clock where the
message has one (``time_boot_ms`` / ``time_usec``), else the receive time (``link.loss`` says why).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from gcs.analysis.load import Flight
from gcs.recorder.writer import RAW_TOPIC, RX_PREFIX
from link.loss import LossCounter

GAP_S = 0.5


@dataclass(frozen=True)
class LinkReport:
    """``sources``: [{sysid, compid, received, lost, loss_fraction, bursts, longest_burst, longest_silence_s,
    duplicates, late, rate_hz}] (bursts: runs of consecutive lost frames; longest_silence_s: wall s between
    two frames of the source; rate_hz: its measured send rate, frames/s); ``messages``: NAME -> {count,
    rate_hz} (received per wall-clock s over the file's receive span); ``gaps``: silences of the vehicle's
    source longer than ``gap_threshold_s`` as {t_s (vehicle s at the gap's start), log_s (wall s since the
    first received message), duration_s (wall s)}; ``span_s``: wall s from first to last received message;
    ``longest_silence_s``: the vehicle source's longest silence, wall s."""

    sources: list[dict[str, float | int]]
    messages: dict[str, dict[str, float | int]]
    gaps: list[dict[str, float]]
    gap_threshold_s: float = GAP_S
    span_s: float = 0.0
    longest_silence_s: float = 0.0

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def lost_count(seq: np.ndarray, log_ns: np.ndarray | None = None) -> int:
    """Frames lost in one source's receive-ordered sequence numbers (``link.loss``); with ``log_ns`` (receive
    times, ns) a gap longer than the sequence can say is counted from the time it lasted."""
    t_s = np.zeros(seq.size) if log_ns is None else (log_ns - log_ns[:1]).astype(float) / 1e9
    c = LossCounter()
    for q, t in zip(seq.tolist(), t_s.tolist(), strict=True):
        c.add(q, t)
    return c.lost


def _sender_s(msgs: list[tuple[int, int, dict[str, object]]]) -> np.ndarray:
    """The sender's clock of each message, s (NaN for a message type without one)."""
    first = msgs[0][2]
    key, scale = ("time_boot_ms", 1e3) if "time_boot_ms" in first else ("time_usec", 1e6)
    if key not in first:
        return np.full(len(msgs), np.nan)
    return np.array([float(m[2][key]) for m in msgs]) / scale  # type: ignore[arg-type]  (validated ints)


def _rx_columns(flight: Flight) -> dict[str, tuple[np.ndarray, ...]]:
    """Per received topic name: (log_time_ns, sysid, compid, seq, file place, sender s) arrays."""
    out = {}
    for topic, msgs in flight.topics.items():
        if not topic.startswith(RX_PREFIX) or topic == RAW_TOPIC or not msgs:
            continue
        log = np.fromiter((m[0] for m in msgs), dtype=np.int64, count=len(msgs))
        hdr = np.array([(m[2]["_sysid"], m[2]["_compid"], m[2]["_seq"]) for m in msgs], dtype=np.int64)
        place = flight.rx_order.get(topic)
        if place is None or place.size != len(msgs):
            place = log
        out[topic[len(RX_PREFIX):]] = (log, hdr[:, 0], hdr[:, 1], hdr[:, 2], place, _sender_s(msgs))
    return out


def _sources(cols: dict[str, tuple[np.ndarray, ...]]) -> list[dict[str, float | int]]:
    log, sysid, compid, seq, place, sender = (np.concatenate([c[i] for c in cols.values()]) for i in range(6))
    order = np.argsort(place, kind="stable")  # receive order as recorded
    log, sysid, compid, seq, sender = log[order], sysid[order], compid[order], seq[order], sender[order]
    out = []
    for s, c in sorted(set(zip(sysid.tolist(), compid.tolist(), strict=True))):
        mine = (sysid == s) & (compid == c)
        counter = LossCounter()
        t_s = (log[mine] - log[mine][0]).astype(float) / 1e9
        for q, t, st in zip(seq[mine].tolist(), t_s.tolist(), sender[mine].tolist(), strict=True):
            counter.add(q, t, None if st != st else st)
        st = counter.stats()
        out.append({"sysid": int(s), "compid": int(c), "received": st.received, "lost": st.lost,
                    "loss_fraction": st.loss_fraction, "bursts": st.bursts, "longest_burst": st.longest_burst,
                    "longest_silence_s": st.longest_silence_s, "duplicates": st.duplicates, "late": st.late,
                    "rate_hz": st.rate_hz})
    return out


def _gaps(flight: Flight, cols: dict[str, tuple[np.ndarray, ...]], first_ns: int) -> list[dict[str, float]]:
    s, c = flight.source
    log = np.sort(np.concatenate([v[0][(v[1] == s) & (v[2] == c)] for v in cols.values()]))
    if log.size < 2:
        return []
    dt = np.diff(log) / 1e9
    idx = np.nonzero(dt > GAP_S)[0]
    t_v = flight.to_vehicle_time(log[idx])
    return [{"t_s": float(t_v[j]), "log_s": float((log[i] - first_ns) / 1e9), "duration_s": float(dt[i])}
            for j, i in enumerate(idx)]


def link_report(flight: Flight) -> LinkReport:
    """The link figures of a flight (see :class:`LinkReport`)."""
    cols = _rx_columns(flight)
    if not cols:
        return LinkReport(sources=[], messages={}, gaps=[])
    first = min(int(c[0].min()) for c in cols.values())
    last = max(int(c[0].max()) for c in cols.values())
    span = (last - first) / 1e9
    rates = {name: {"count": int(c[0].size), "rate_hz": (c[0].size / span) if span > 0 else 0.0}
             for name, c in sorted(cols.items())}
    sources = _sources(cols)
    vehicle = [x for x in sources if (x["sysid"], x["compid"]) == flight.source]
    return LinkReport(sources=sources, messages=rates, gaps=_gaps(flight, cols, first), span_s=span,
                      longest_silence_s=float(vehicle[0]["longest_silence_s"]) if vehicle else 0.0)
