"""Pure text of the status panel: ``status_lines(state, link)`` (no widgets, testable alone)."""

from __future__ import annotations

from pathlib import Path

from gcs.client import LinkHealth, State, StatusText
from gcs.tui.models import LiveHover
from link.profile import LAW_NAMES, law_name

#: The order the ``c`` key cycles through: every law of the profile, in code order.
LAW_CYCLE: tuple[str, ...] = LAW_NAMES


#: STATUSTEXT severity names (MAV_SEVERITY 0..7).
SEVERITY = ("EMERG", "ALERT", "CRIT", "ERROR", "WARN", "NOTICE", "INFO", "DEBUG")

_CONTROL = {c: f"\\x{c:02x}" for c in (*range(0x20), 0x7F, *range(0x80, 0xA0))}


def printable(text: str) -> str:
    """``text`` with control characters (terminal escapes among them) shown as ``\\xNN``: a vehicle's
    STATUSTEXT must not move the cursor or recolour the terminal."""
    return text.translate(_CONTROL)


def next_law(law: int | None) -> str:
    """The law after ``law`` (a CTL_LAW value) in ``LAW_CYCLE``; ``"csmc"`` when unknown."""
    name = law_name(law)
    if name not in LAW_CYCLE:
        return LAW_CYCLE[0]
    return LAW_CYCLE[(LAW_CYCLE.index(name) + 1) % len(LAW_CYCLE)]


def altitude_m(state: State) -> float | None:
    """Height above home, m: GLOBAL_POSITION_INT's relative altitude, else the local ENU up."""
    if state.geodetic is not None:
        return state.geodetic.relative_alt_m
    if state.position_enu is not None:
        return state.position_enu[2]
    return None


def _f(value: float | None, fmt: str) -> str:
    if value is None:
        return "--"
    text = format(value, fmt)
    return text[1:] if text.startswith("-") and not text.strip("-0.") else text  # no "-0.0"


def _triple(values: tuple[float, float, float] | None, labels: str, fmt: str) -> str:
    if values is None:
        return " ".join(f"{c} --" for c in labels)
    return " ".join(f"{c} {_f(v, fmt)}" for c, v in zip(labels, values, strict=True))


def status_lines(state: State, link: LinkHealth) -> list[str]:
    """The status panel, one string per line, each at most 78 characters."""
    t_s = None if state.time_boot_ms is None else state.time_boot_ms / 1000.0
    law = "--" if state.law is None else law_name(state.law) or str(state.law)
    armed = "ARMED" if state.armed else "disarmed"
    battery = None if state.battery_fraction is None else 100.0 * state.battery_fraction
    wind = "Wind --" if state.wind is None else (
        f"Wind {state.wind.speed_m_s:.1f} m/s from {state.wind.from_deg:03.0f}°")
    if link.lost:
        health = "LOST"
    else:
        health = "ok"
    hb = "--" if link.since_heartbeat_s is None else f"{link.since_heartbeat_s:.1f} s"
    return [
        f"Mode {state.mode or '--'}  {armed}  {state.landed_state or '--'}  t {_f(t_s, '.1f')} s  Law {law}",
        f"Pos {_triple(state.position_enu, 'ENU', '.2f')} m   Alt {_f(altitude_m(state), '.1f')} m",
        f"Vel {_triple(state.velocity_ned, 'NED', '.1f')} m/s   "
        f"Att {_triple(state.attitude_deg, 'RPY', '.0f')}°",
        f"Battery {_f(battery, '.0f')} %   {wind}",
        _link_line(health, link, hb),
    ]


def _link_line(health: str, link: LinkHealth, hb: str) -> str:
    """``Link ok  loss 0.1 %: 12 in 3 bursts  gap 0.6 s  heartbeat 0.3 s ago`` (loss counted so that a burst
    cannot hide it; the longest silence of the vehicle; the heartbeat's age). The counts shorten (12k) to
    keep the line within 78 characters."""
    def n(v: int) -> str:
        return f"{v}" if v < 10_000 else f"{v // 1000}k" if v < 10_000_000 else f"{v // 1_000_000}M"
    loss = f"loss {100.0 * link.loss_fraction:.1f} %"
    if link.lost_frames:
        loss += f": {n(link.lost_frames)} in {n(link.bursts)} burst{'s' if link.bursts != 1 else ''}"
    gap = f"  gap {link.longest_silence_s:.1f} s" if link.longest_silence_s >= 0.5 else ""
    return f"Link {health}  {loss}{gap}  heartbeat {hb} ago"[:78]


def hover_lines(hover: LiveHover, recording: Path | None) -> list[str]:
    """The hover-score panel (at most 28 characters a line): the live score of ``hover`` and the recording."""
    e, n, u = hover.objective_enu_m
    lines = [f"obj {e:g}, {n:g}, {u:g} m" + ("" if hover.objective_set else " (default)")]
    sc = hover.score
    if sc is None:
        lines += ["RMS -- m", "no samples yet" if hover.samples == 0 else "scoring…"]
    else:
        t_in = "--" if sc.time_to_within_0p1_s is None else f"{sc.time_to_within_0p1_s:.1f} s"
        lines += [f"RMS {sc.rms_3d_m:.3f} m  max {sc.max_abs_m:.2f}",
                  f"≤0.1 m {100 * sc.fraction_within_0p1:.0f} %  in {t_in}",
                  f"steady {sc.steady_state_m:.3f} m",
                  f"win {sc.window_s[0]:.1f}–{sc.window_s[1]:.1f} s"]
    lines.append("REC " + recording.name if recording is not None else "not recording (s)")
    return [line[:28] for line in lines]


def new_statustexts(entries: list[StatusText], last: StatusText | None) -> tuple[list[StatusText], StatusText | None]:
    """The STATUSTEXTs in ``entries`` after ``last`` (the newest one already shown), and the new newest."""
    start = 0
    if last is not None:
        for i in range(len(entries) - 1, -1, -1):
            if entries[i] is last:
                start = i + 1
                break
    return entries[start:], entries[-1] if entries else last


def statustext_line(st: StatusText) -> str:
    """``[WARN] text``, control characters made visible (the level word first: ``gcs.tui.alerts`` colours by it)."""
    sev = SEVERITY[st.severity] if 0 <= st.severity < len(SEVERITY) else str(st.severity)
    # PX4 ends a text that it also sent as an event with a tab (QGroundControl's cue to drop one)
    return f"[{sev}] {printable(st.text.rstrip(chr(9)))}"


def statustext_lines(entries: list[StatusText], last: StatusText | None) -> tuple[list[str], StatusText | None]:
    """The event-log lines of the STATUSTEXTs in ``entries`` after ``last`` (the newest one already logged), and
    the new newest: ``[WARN] text``, control characters made visible."""
    new, newest = new_statustexts(entries, last)
    return [statustext_line(st) for st in new], newest
