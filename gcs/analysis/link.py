"""Link quality from the received topics: loss from ``_seq`` gaps per source (sysid, compid), the rate of
each message type, and silences.

Times here are log (receive) times, the ground station's wall clock, because the link lives there; gap
starts are also given on the vehicle time base. Loss per source: the received messages of all
``/mavlink/<NAME>`` topics from that source in receive order; a sequence step d = (seq − previous) mod 256
with 1 < d ≤ 128 counts d − 1 lost, d = 0 or d > 128 (a duplicate or a reordering) counts none.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from gcs.analysis.load import Flight
from gcs.recorder.writer import RAW_TOPIC, RX_PREFIX

GAP_S = 0.5
MAX_STEP = 128


@dataclass(frozen=True)
class LinkReport:
    """``sources``: [{sysid, compid, received, lost, loss_fraction}]; ``messages``: NAME -> {count,
    rate_hz} (received per wall-clock s over the file's receive span); ``gaps``: silences of the vehicle's
    source longer than ``gap_threshold_s`` as {t_s (vehicle s at the gap's start), log_s (wall s since the
    first received message), duration_s (wall s)}; ``span_s``: wall s from first to last received message."""

    sources: list[dict[str, float | int]]
    messages: dict[str, dict[str, float | int]]
    gaps: list[dict[str, float]]
    gap_threshold_s: float = GAP_S
    span_s: float = 0.0

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def lost_count(seq: np.ndarray) -> int:
    """Messages lost in a receive-ordered sequence-number stream (rule in the module docstring)."""
    if seq.size < 2:
        return 0
    d = np.mod(np.diff(seq.astype(np.int64)), 256)
    step = d[(d > 1) & (d <= MAX_STEP)]
    return int(np.sum(step - 1))


def _rx_columns(flight: Flight) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Per received topic name: (log_time_ns, sysid, compid, seq) arrays."""
    out = {}
    for topic, msgs in flight.topics.items():
        if not topic.startswith(RX_PREFIX) or topic == RAW_TOPIC or not msgs:
            continue
        log = np.fromiter((m[0] for m in msgs), dtype=np.int64, count=len(msgs))
        hdr = np.array([(m[2].get("_sysid", -1), m[2].get("_compid", -1), m[2].get("_seq", 0)) for m in msgs],
                       dtype=np.int64)
        out[topic[len(RX_PREFIX):]] = (log, hdr[:, 0], hdr[:, 1], hdr[:, 2])
    return out


def _sources(cols: dict[str, tuple[np.ndarray, ...]]) -> list[dict[str, float | int]]:
    log = np.concatenate([c[0] for c in cols.values()])
    sysid, compid, seq = (np.concatenate([c[i] for c in cols.values()]) for i in (1, 2, 3))
    order = np.argsort(log, kind="stable")
    sysid, compid, seq = sysid[order], compid[order], seq[order]
    out = []
    for s, c in sorted(set(zip(sysid.tolist(), compid.tolist(), strict=True))):
        mine = seq[(sysid == s) & (compid == c)]
        lost = lost_count(mine)
        out.append({"sysid": int(s), "compid": int(c), "received": int(mine.size), "lost": lost,
                    "loss_fraction": lost / (mine.size + lost)})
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
    return LinkReport(sources=_sources(cols), messages=rates, gaps=_gaps(flight, cols, first), span_s=span)
