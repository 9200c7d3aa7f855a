"""Alerts and readiness, in memory: the ready line from SYS_STATUS / HEARTBEAT / link health, the event log's
colours by severity, and the notifications for CRITICAL and worse (gcs/tui/alerts.py)."""

from __future__ import annotations

import asyncio

from rich.text import Text
from textual.app import App, ComposeResult

from gcs.client import LinkHealth, State, StatusText
from gcs.client.state import apply
from gcs.tui.alerts import (
    LINE_STYLES,
    EventLog,
    ReadyIndicator,
    SeverityHighlighter,
    failing_sensors,
    notify_alerts,
    readiness,
)
from gcs.tui.status import new_statustexts, statustext_line, statustext_lines
from link.dialect import mav

GYRO, MAG, GPS, PREARM = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO, mav.MAV_SYS_STATUS_SENSOR_3D_MAG,
                          mav.MAV_SYS_STATUS_SENSOR_GPS, mav.MAV_SYS_STATUS_PREARM_CHECK)
ALL = GYRO | MAG | GPS | PREARM


def _link(**kw: object) -> LinkHealth:
    base: dict[str, object] = {"received_frames": 10, "lost_frames": 0, "loss_fraction": 0.0,
                               "message_rates_hz": {}, "bytes_per_s": 0.0, "since_heartbeat_s": 0.2,
                               "rtt_s": None, "lost": False}
    base.update(kw)
    return LinkHealth(**base)  # type: ignore[arg-type]


def _state(present: int = ALL, enabled: int = ALL, health: int = ALL, *, armed: bool = False,
           system_status: int = mav.MAV_STATE_STANDBY, texts: tuple[tuple[int, str], ...] = ()) -> State:
    s = State()
    apply(s, mav.MAVLink_sys_status_message(present, enabled, health, 100, 4000, -1, 90, 0, 0, 0, 0, 0, 0))
    apply(s, mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4,
                                           mav.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0, 0, system_status, 3))
    for sev, text in texts:
        apply(s, mav.MAVLink_statustext_message(sev, text.encode(), 0, 0))
    return s


def test_state_keeps_the_sys_status_bits_and_the_heartbeat_status() -> None:
    s = _state(health=ALL & ~GPS, system_status=mav.MAV_STATE_CRITICAL)
    assert s.sensors == (ALL, ALL, ALL & ~GPS) and s.system_status == mav.MAV_STATE_CRITICAL
    assert s.prearm_ok is True
    assert State().sensors is None and State().system_status is None


def test_ready_when_the_prearm_bit_is_healthy_and_no_sensor_fails() -> None:
    assert readiness(_state(), _link()) == ("READY to arm", "-ok")


def test_not_ready_names_the_failing_sensors_and_the_last_reason() -> None:
    text, level = readiness(_state(health=ALL & ~PREARM & ~GPS & ~MAG,
                                   texts=((mav.MAV_SEVERITY_INFO, "Mode Hold"),
                                          (mav.MAV_SEVERITY_CRITICAL, "Preflight Fail: GPS fix too low"),
                                          (mav.MAV_SEVERITY_INFO, "ignored: not a warning"))), _link())
    assert level == "-bad"
    assert text == "NOT READY  pre-arm checks fail  unhealthy: MAG, GPS  last: Preflight Fail: GPS fix too low"
    # a sensor not enabled does not count; one unhealthy with the pre-arm bit still healthy is named too
    assert readiness(_state(enabled=ALL & ~GPS, health=ALL & ~GPS), _link()) == ("READY to arm", "-ok")
    assert readiness(_state(health=ALL & ~GYRO), _link()) == ("NOT READY  unhealthy: GYRO", "-bad")
    assert failing_sensors((0xFFFFFFFF, 0xFFFFFFFF, 0)) [:3] == ["GYRO", "ACCEL", "MAG"]
    assert "PREARM_CHECK" not in failing_sensors((0xFFFFFFFF, 0xFFFFFFFF, 0))


def test_without_the_prearm_bit_or_sys_status_the_line_says_it_does_not_know() -> None:
    assert readiness(_state(present=ALL & ~PREARM, health=ALL & ~PREARM), _link())[1] == "-unknown"
    s = State()
    apply(s, mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, 3, 3))
    assert readiness(s, _link()) == ("Ready --  no SYS_STATUS yet", "-unknown")
    assert readiness(None, None) == ("Ready --  not connected", "-unknown")


def test_failsafe_link_lost_armed_and_lossy_link() -> None:
    fs = _state(armed=True, health=ALL & ~PREARM, system_status=mav.MAV_STATE_CRITICAL,
                texts=((mav.MAV_SEVERITY_CRITICAL, "GCS connection lost: holding"),))
    assert readiness(fs, _link()) == ("FAILSAFE  vehicle CRITICAL: GCS connection lost: holding", "-bad")
    # in the air the vehicle's pre-arm bit fails ("not landed"): armed says ARMED, not NOT READY
    flying = _state(armed=True, health=ALL & ~PREARM, system_status=mav.MAV_STATE_ACTIVE)
    assert readiness(flying, _link()) == ("ARMED", "-ok")
    assert readiness(flying, _link(loss_fraction=0.12)) == ("ARMED  link loss 12 %", "-warn")
    assert readiness(fs, _link(lost=True, since_heartbeat_s=4.2)) == (
        "LINK LOST  no heartbeat from the vehicle for 4.2 s", "-bad")
    assert readiness(_state(), _link(loss_fraction=0.5))[1] == "-warn"


def test_a_vehicle_text_cannot_recolour_or_escape_the_line() -> None:
    s = _state(health=ALL & ~PREARM, texts=((mav.MAV_SEVERITY_WARNING, "\x1b[2Jbad\x07"),))
    assert "\\x1b[2Jbad\\x07" in readiness(s, _link())[0]
    line = statustext_line(StatusText(mav.MAV_SEVERITY_INFO, "[CRIT] fake"))
    assert line == "[INFO] [CRIT] fake"
    t = Text(line)
    SeverityHighlighter().highlight(t)
    assert t.spans == []  # an INFO text that says [CRIT] stays plain


def test_warning_and_worse_lines_are_coloured_others_plain() -> None:
    for sev in range(8):
        t = Text(statustext_line(StatusText(sev, "x")))
        SeverityHighlighter().highlight(t)
        name = t.plain[1:t.plain.index("]")]
        if sev <= mav.MAV_SEVERITY_WARNING:
            assert [str(sp.style) for sp in t.spans] == [LINE_STYLES[name]] and t.spans[0].end == len(t.plain)
        else:
            assert t.spans == []
    assert LINE_STYLES["CRIT"] != LINE_STYLES["WARN"] != LINE_STYLES["ERROR"]
    for ours in ("arm: accepted", "connected to system 1", "gust: not available on this vehicle"):
        t = Text(ours)
        SeverityHighlighter().highlight(t)
        assert t.spans == []


def test_new_statustexts_is_what_statustext_lines_logs() -> None:
    a, b, c = StatusText(6, "a"), StatusText(4, "b"), StatusText(2, "c")
    assert new_statustexts([a, b, c], a) == ([b, c], c)
    assert statustext_lines([a, b, c], a) == (["[WARN] b", "[CRIT] c"], c)
    assert new_statustexts([], None) == ([], None)


class _LogApp(App[None]):
    def compose(self) -> ComposeResult:
        yield EventLog(id="events")


def test_critical_and_worse_notify_and_the_log_renders_them_in_colour() -> None:
    async def run() -> None:
        app = _LogApp()
        async with app.run_test(size=(80, 24)) as pilot:
            texts = [StatusText(s, f"text {s}") for s in (mav.MAV_SEVERITY_INFO, mav.MAV_SEVERITY_WARNING,
                                                         mav.MAV_SEVERITY_CRITICAL, mav.MAV_SEVERITY_EMERGENCY)]
            log = app.query_one(EventLog)
            for st in texts:
                log.write_line(statustext_line(st))
            assert notify_alerts(app, texts) == 2
            await pilot.pause()
            notes = list(app._notifications)
            assert [(n.title, n.message, n.severity) for n in notes] == [
                ("Vehicle CRIT", "text 2", "error"), ("Vehicle EMERG", "text 0", "error")]
            # the rendered lines carry the colours (the INFO line has none of the alert styles)
            strips = [log.render_line(y) for y in range(4)]
            styles = [{str(seg.style) for seg in strip if seg.text.strip()} for strip in strips]
            assert not any("on red" in s or "yellow" in s for s in styles[0])
            assert any("yellow" in s for s in styles[1])
            assert any("on red" in s for s in styles[2]) and any("on red" in s for s in styles[3])
    asyncio.run(run())


def test_px4_reports_the_prearm_bit_in_health_alone() -> None:
    # PX4 v1.18 SIH, measured: present 0x300c02f, enabled 0x301c02f (no PREARM bit); health 0x1320c83f while its
    # checks pass, 0x320c83f while one fails (COM_CPU_MAX 1: "Preflight Fail: CPU load too high: 11.5%")
    present, enabled = 0x300C02F, 0x301C02F
    passing = _state(present, enabled, 0x1320C83F)
    assert readiness(passing, _link()) == ("READY to arm", "-ok")
    failing = _state(present, enabled, 0x320C83F,
                     texts=((mav.MAV_SEVERITY_CRITICAL, "Preflight Fail: CPU load too high: 11.5%"),
                            (mav.MAV_SEVERITY_CRITICAL, "Arming denied: Resolve system health failures first\t")))
    # before the bit was ever seen the line cannot tell (a PX4 that just booted, or a vehicle without the bit)
    assert readiness(failing, _link())[1] == "-unknown"
    # once seen, its absence means failing; the reason is PX4's Preflight Fail line, not the generic refusal
    assert readiness(failing, _link(), prearm_seen=True) == (
        "NOT READY  pre-arm checks fail  last: Preflight Fail: CPU load too high: 11.5%", "-bad")


def test_the_indicator_remembers_that_the_vehicle_reports_the_bit() -> None:
    async def run() -> None:
        class _App(App[None]):
            def compose(self) -> ComposeResult:
                yield ReadyIndicator(id="ready")

        app = _App()
        async with app.run_test(size=(80, 24)):
            ready = app.query_one(ReadyIndicator)
            failing = _state(0x300C02F, 0x301C02F, 0x320C83F)
            ready.show(failing, _link())
            assert ready.level == "-unknown"
            ready.show(_state(0x300C02F, 0x301C02F, 0x1320C83F), _link())
            assert (ready.text, ready.level) == ("READY to arm", "-ok") and ready.has_class("-ok")
            ready.show(failing, _link())
            assert ready.text.startswith("NOT READY") and ready.has_class("-bad") and not ready.has_class("-ok")
            ready.show(None, None)  # disconnected: forgotten
            ready.show(failing, _link())
            assert ready.level == "-unknown"
    asyncio.run(run())
