"""One file's analysis as a :class:`FileReport` (its ``to_dict()`` is one element of the JSON ``files``
list, README "gcs analyse") and the human-readable text report."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike
from typing import Any

from controllers.metrics import WINDOW_GIVEN, WINDOW_GUST, WINDOW_WHOLE_RECORD, HoverScore
from gcs.analysis.controller import CHANNELS, ControllerReport, analyse_controller
from gcs.analysis.hover import score
from gcs.analysis.link import LinkReport, link_report
from gcs.analysis.load import Flight, load_flight
from gcs.analysis.segments import LawSegment, law_segments
from gcs.analysis.signing import SigningReport, render_signing
from gcs.analysis.summary import Summary, summary
from gcs.analysis.tracking import Leg, legs
from gcs.recorder.reader import Wrap


@dataclass(frozen=True)
class FileReport:
    """Everything ``gcs analyse`` says about one file (names as in the JSON)."""

    path: str
    recovered: bool
    messages: int
    bytes_read: int
    file_bytes: int
    hover: HoverScore
    controller: ControllerReport | None
    tracking: list[Leg]
    link: LinkReport
    summary: Summary
    clock_restarts: int = 0
    skipped_messages: dict[str, int] | None = None
    bogus_timestamps: int = 0
    t0_boot_s: float | None = None  # vehicle time 0 on the vehicle's boot clock (the first position sample)
    signing: SigningReport | None = None
    segments: list[LawSegment] | None = None  # the law segments, each scored (gcs.analysis.segments)

    def to_dict(self) -> dict[str, Any]:
        """One element of the JSON ``files`` list (NaN/±inf are left to the JSON writer)."""
        return {"path": self.path, "recovered": self.recovered, "clock_restarts": self.clock_restarts,
                "messages": self.messages,
                "bytes_read": self.bytes_read, "file_bytes": self.file_bytes, "hover": self.hover.to_dict(),
                "controller": None if self.controller is None else self.controller.to_dict(),
                "tracking": tracking_dict(self.tracking), "link": self.link.to_dict(),
                "summary": self.summary.to_dict(), "skipped_messages": dict(self.skipped_messages or {}),
                "bogus_timestamps": self.bogus_timestamps, "t0_boot_s": self.t0_boot_s,
                "signing": None if self.signing is None else self.signing.to_dict(),
                "segments": [seg.to_dict() for seg in self.segments or ()]}


def tracking_dict(flown: list[Leg]) -> dict[str, Any] | None:
    """``{"legs": [...], "rms_m", "max_m"}`` over all legs' samples, or None for a non-mission flight."""
    if not flown:
        return None
    n = sum(leg.samples for leg in flown)
    ms = sum(leg.rms_m**2 * leg.samples for leg in flown) / n
    return {"legs": [leg.to_dict() for leg in flown], "rms_m": ms**0.5, "max_m": max(leg.max_m for leg in flown)}


def analyse_flight(flight: Flight, *, objective: Sequence[float] | None = None,
                   window: Sequence[float] | None = None) -> FileReport:
    """All figures of a loaded flight. ``objective``: ENU m; ``window``: (T0, T1) vehicle s."""
    hs = score(flight, objective_enu_m=objective, window_s=window)
    w = (hs.window_s[0], hs.window_s[1])
    return FileReport(path=flight.path, recovered=flight.recovered, messages=flight.messages,
                      bytes_read=flight.bytes_read, file_bytes=flight.file_bytes, hover=hs,
                      controller=analyse_controller(flight, w), tracking=legs(flight), link=link_report(flight),
                      summary=summary(flight), clock_restarts=flight.clock_restarts,
                      skipped_messages=dict(flight.skipped), bogus_timestamps=flight.bogus_timestamps,
                      t0_boot_s=flight.t0_boot_s, signing=flight.signing, segments=law_segments(flight, hs))


def analyse_file(path: str | PathLike[str], *, objective: Sequence[float] | None = None,
                 window: Sequence[float] | None = None, wrap: Wrap | None = None,
                 signing_key: bytes | None = None) -> FileReport:
    """Analyse one MCAP recording (finished or truncated).

    Args:
        path: the ``.mcap`` file.
        objective: (e, n, u) ENU m; default the last objective in ``/gcs/events``, else (1, 1, 1).
        window: (T0, T1) s of vehicle time; default the gust window from WIND_COV, else the whole record.
        wrap: optional wrapper of the opened file (a progress bar reader).
        signing_key: verify every received frame's signature offline with it (the report's ``signing.offline``).

    Raises:
        gcs.analysis.AnalysisError: no position data, a window outside the flight.
        gcs.recorder.reader.RecordingReadError: not an MCAP file. OSError: cannot be read.
    """
    return analyse_flight(load_flight(path, wrap=wrap, signing_key=signing_key), objective=objective, window=window)


def score_hover(path: str | PathLike[str], *, objective: Sequence[float] | None = None,
                window: Sequence[float] | None = None) -> dict[str, Any]:
    """The hover score dict of one recording (the JSON ``hover`` object); arguments as :func:`analyse_file`."""
    return score(load_flight(path), objective_enu_m=objective, window_s=window).to_dict()


# ---------------------------------------------------------------- text report

def _f(x: float | None, fmt: str = ".3f") -> str:
    return "-" if x is None else format(x, fmt)


def _vec(v: Sequence[float], fmt: str = ".3f") -> str:
    return "(" + ", ".join(format(x, fmt) for x in v) + ")"


def _text_header(r: FileReport) -> list[str]:
    lines = [f"== {r.path}", f"messages: {r.messages:,}"]
    if r.recovered:
        pct = 100.0 * r.bytes_read / r.file_bytes if r.file_bytes else 0.0
        lines.append(f"recovered: truncated file, read as a stream: {r.messages:,} messages from the first "
                     f"{r.bytes_read:,} of {r.file_bytes:,} bytes ({pct:.0f} %), {r.summary.duration_s:.1f} s of "
                     "vehicle time")
    if r.skipped_messages:
        n = sum(r.skipped_messages.values())
        what = ", ".join(f"{t} {k:,}" for t, k in sorted(r.skipped_messages.items()))
        lines.append(f"recovered: skipped {n:,} message(s) that could not be decoded or were malformed ({what})")
    if r.bogus_timestamps:
        lines.append(f"clock: ignored {r.bogus_timestamps} position sample(s) with a bogus time_boot_ms (off the "
                     "vehicle's clock, not a restart)")
    if r.clock_restarts:
        lines.append(f"clock restarted: the vehicle's time went back {r.clock_restarts} time(s) (a reboot or a "
                     "restarted simulator); what follows is from after the last restart only")
    s = r.summary
    t0 = "" if r.t0_boot_s is None else f" (0 = boot {r.t0_boot_s:.3f} s)"
    lines.append(f"duration: {s.duration_s:.1f} s vehicle time{t0}, {s.log_duration_s:.1f} s wall time")
    return lines


#: How the text report names each ``HoverScore.window_source``.
WINDOW_SOURCE_TEXT = {WINDOW_GIVEN: "given", WINDOW_GUST: "the gust in WIND_COV",
                      WINDOW_WHOLE_RECORD: "the whole record: no gust found, take-off included"}


def _text_hover(h: HoverScore) -> list[str]:
    return [f"hover score (objective {_vec(h.objective_enu_m, '.2f')} m ENU, window "
            f"{h.window_s[0]:.2f}:{h.window_s[1]:.2f} s, "
            f"{WINDOW_SOURCE_TEXT.get(h.window_source, h.window_source)}):",
            f"  rms_3d {h.rms_3d_m:.3f} m   rms [e n u] {_vec(h.rms_m)} m   mean|e| {_vec(h.mean_abs_m)} m",
            f"  max {h.max_abs_m:.3f} m   steady state {h.steady_state_m:.3f} m   "
            + ("never stays within 0.1 m" if h.time_to_within_0p1_s is None
               else f"within 0.1 m for good after {h.time_to_within_0p1_s:.2f} s")
            + f"   fraction within 0.1 m {h.fraction_within_0p1:.2f}"]


def _text_controller(c: ControllerReport | None) -> list[str]:
    if c is None:
        return ["controller: no CTL array in the log"]
    lines = [f"controller: law {c.law or '?'}, {c.samples} CTL samples in the window"]
    if c.chatter_index is not None:
        lines.append("  chattering index [U1 U2 U3 U4] (total variation per s): "
                     + ", ".join(f"{v:.4g}" for v in c.chatter_index))
    srcs = "/".join(sorted({s for s in c.slope_source.values() if s}))
    if not srcs:  # PID has no sliding surface; or neither the params nor a consistent CTL array were logged
        lines.append("  sliding slopes c [1/s]: not in the log" + (" (PID has none)" if c.law == "pid" else ""))
    else:
        slopes = ", ".join(f"{ch} {_f(c.slopes[ch], '.3g')}" for ch in CHANNELS)
        lines.append(f"  sliding slopes c [1/s] (from {srcs}): {slopes}")
    return lines


def _text_segments(segs: list[LawSegment] | None) -> list[str]:
    """One line per law segment (none without a law in the log)."""
    if not segs:
        return []
    lines = [f"law segments ({len(segs)}, from {segs[0].source}; scored over each one's part of the hover window):"]
    for s in segs:
        head = (f"  {s.law:<5} {s.t_s[0]:.2f}-{s.t_s[1]:.2f} s ({s.duration_s:.2f} s; log {s.log_s[0]:.2f}-"
                f"{s.log_s[1]:.2f} s)")
        if s.hover is None:
            lines += [head + ":", f"        not scored: {s.unscored}"]
            continue
        h = s.hover
        settle = "never within 0.1 m for good" if h.time_to_within_0p1_s is None else \
            f"within 0.1 m for good after {h.time_to_within_0p1_s:.2f} s"
        lines += [f"{head}: rms_3d {h.rms_3d_m:.3f} m  max {h.max_abs_m:.3f} m  fraction within 0.1 m "
                  f"{h.fraction_within_0p1:.2f}",
                  f"        scored {h.window_s[0]:.2f}:{h.window_s[1]:.2f} s ({s.samples} samples), {settle}"]
    return lines


def _text_tracking(flown: list[Leg]) -> list[str]:
    if not flown:
        return []
    lines = ["mission tracking (distance to the active leg):"]
    for leg in flown:
        src = "start" if leg.from_seq is None else f"#{leg.from_seq}"
        lines.append(f"  leg {src} -> #{leg.to_seq}  {leg.t_s[0]:7.2f}:{leg.t_s[1]:7.2f} s  rms {leg.rms_m:.3f} m"
                     f"  max {leg.max_m:.3f} m")
    return lines


def _text_link(lk: LinkReport) -> list[str]:
    lines = ["link:"]
    for s in lk.sources:
        lines.append(f"  source {s['sysid']}/{s['compid']}: {s['received']:,} received, {s['lost']:,} lost "
                     f"({100 * float(s['loss_fraction']):.2f} %) in {s['bursts']:,} burst(s) (longest "
                     f"{s['longest_burst']:,}), longest silence {float(s['longest_silence_s']):.2f} s")
    rates = ", ".join(f"{n} {m['rate_hz']:.1f}" for n, m in lk.messages.items())
    lines.append(f"  rates [Hz wall]: {rates}")
    longest = max((g["duration_s"] for g in lk.gaps), default=0.0)
    lines.append(f"  gaps > {lk.gap_threshold_s:g} s: {len(lk.gaps)} (longest {longest:.2f} s)")
    return lines


def _timeline(s: Summary) -> str:
    """Mode changes and the heartbeat gaps of LOST_AFTER_S or more, in time order."""
    items: list[tuple[float, str]] = [(m["t_s"], f"{m['mode']}{'*' if m['armed'] else ''}@{m['t_s']:.1f}s")
                                      for m in s.modes]
    items += [(g["t_s"], f"[no heartbeat {g['t_s']:.1f}-{g['end_t_s']:.1f}s, {g['duration_s']:.1f} s wall]")
              for g in s.heartbeat_gaps if g["duration_s"] >= s.lost_after_s]
    return " -> ".join(text for _t, text in sorted(items, key=lambda it: it[0]))


def _text_summary(s: Summary) -> list[str]:
    lines = ["modes: " + (_timeline(s) or "no vehicle heartbeat")]
    if s.modes:
        lines[0] += "   (* armed)"
    if s.heartbeat_gaps:
        longest = max(g["duration_s"] for g in s.heartbeat_gaps)
        long_ = sum(1 for g in s.heartbeat_gaps if g["duration_s"] >= s.lost_after_s)
        lines.append(f"  heartbeats missing: {len(s.heartbeat_gaps)} gap(s), longest {longest:.1f} s; "
                     f"{long_} of {s.lost_after_s:g} s or more (drawn above)")
    lines.append(f"events: {len(s.events)}")
    lines += [f"  {e['t_s']:8.2f} s  {e['kind']}  {e['data']}" for e in s.events]
    return lines


def render_text(r: FileReport) -> str:
    """The human-readable report of one file (several lines, no trailing newline)."""
    mixed = len({s.law for s in r.segments or () if s.window_s is not None}) > 1
    note = ["  the law changed inside the window: these figures mix laws (law segments below)"] if mixed else []
    parts = (_text_header(r) + _text_hover(r.hover) + _text_controller(r.controller) + note + _text_segments(r.segments)
             + _text_tracking(r.tracking)
             + _text_link(r.link) + (render_signing(r.signing) if r.signing is not None else [])
             + _text_summary(r.summary))
    return "\n".join(parts)
