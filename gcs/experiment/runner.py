"""One Experiment I flight per law over MAVLink: the vehicle process, the phases, the "settled" rule.

Phases of one law (each announced to the progress display and written to ``/gcs/events`` as
``{"kind": "experiment", "data": {"law": ..., "phase": ...}}``):

``start``    a seeded ``sim-vehicle --preset PRESET`` on a free loopback UDP port (not with ``--connect``), with
             the experiment's signing key if one was given, else with a fresh temporary signing state
             (``gcs.sim_process``)
``connect``  ``gcs.client.Vehicle.connect`` with the recorder of ``<OUT>/<law>.mcap`` (opened before); a vehicle
             process that exits first ends the wait at once: with status 2 (it refused its arguments, e.g. the
             preset) before the first law flew, the experiment stops (:class:`VehicleRefused`, exit 2)
``law``      ``CTL_LAW`` set (``Vehicle.set_law``) and, when the vehicle streams ``CTL``, confirmed by the
             law index CTL[Ctl.LAW]. With ``--connect`` the vehicle is first probed: one without ``CTL_LAW``
             (PX4, ArduPilot) runs its own controller, so it is flown once, named by its HEARTBEAT's autopilot
             (``px4``, ``ardupilot``, else ``vehicle``), and this phase is left out
``arm``      the objective is recorded (``Vehicle.set_objective``), HOME_POSITION requested, the pre-arm checks
             awaited (SYS_STATUS, when the vehicle reports them), then armed; a TEMPORARILY_REJECTED arm is
             asked again each second for up to ``READY_TIMEOUT_S`` (a PX4 just booted)
``takeoff``  NAV_TAKEOFF to the objective's height; done when the vehicle reports landed state IN_AIR
             (its "Takeoff complete")
``goto``     DO_REPOSITION to the objective
``settle``   until settled (below)
``gust``     MAV_CMD_USER_1 with the gust range, from ``GUST_FROM_DEG``, for ``duration`` s of vehicle time
             (the vehicle ends the gust itself); held until ``duration + GUST_MARGIN_S`` after the ACK
``land``     NAV_LAND (with ``--connect``: RTL, so the next law takes off from home as a fresh vehicle
             does); done when landed state ON_GROUND and disarmed (``COM_DISARM_LAND``)

**Settled**: :mod:`gcs.experiment.settle` (the position and the velocity averaged over 1 s of vehicle time,
time-weighted so that lost samples leave no holes, within 0.1 m (3-D) of the objective and below 0.1 m/s, for
2 s; a window counts only when its samples cover at least half of it); at most ``SETTLE_TIMEOUT_S`` of
vehicle time after the goto was accepted.

Every wait is bounded in vehicle time (``time_boot_ms`` of LOCAL_POSITION_NED) and, against a vehicle
that stopped or a lost link, by ``STALL_S`` of wall time without a position sample. A bound that expires
is a :class:`FlightError` (the law is reported failed with the reason; the next law still runs).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import math
import os
import signal
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from gcs.experiment.readiness import CONNECT_TIMEOUT_S, arm, denied_reason, probe, wait_home, wait_ready
from gcs.experiment.settle import HOLD_S, RADIUS_M, STILL_M
from gcs.experiment.telemetry import (
    INTERRUPT,
    FlightError,
    Telemetry,
    VehicleRefused,
)
from gcs.sim_process import SimVehicle, stop_all
from link.profile import Ctl, ctl_law

log = logging.getLogger(__name__)

#: The gains of the vehicles gcs experiment starts unless ``--preset`` says otherwise.
DEFAULT_PRESET = "default"
#: sim-vehicle's exit status for arguments it refuses (one line on its stderr).
EXIT_USAGE = 2
#: wall s between two looks at our vehicle process while connecting
POLL_S = 0.05
GUST_FROM_DEG = 225.0

SETTLE_TIMEOUT_S = 40.0  # vehicle s after the goto was accepted
TAKEOFF_TIMEOUT_S = 30.0  # vehicle s
LAND_TIMEOUT_S = 60.0  # vehicle s
GUST_MARGIN_S = 0.5  # vehicle s held after the gust's end (WIND_COV runs at 10 Hz)
LAW_CONFIRM_S = 3.0  # wall s for CTL[Ctl.LAW] to show the new law
RESTORE_INTERRUPTED_S = 2.0  # wall s to set a connected vehicle's streams back after Ctrl+C

PHASES = ("start", "connect", "law", "arm", "takeoff", "goto", "settle", "gust", "land")

#: Streams that repeat what others carry, turned off for the flight (SET_MESSAGE_INTERVAL −1) so that the
#: link stays within what the Python recorder takes at 10x: ATTITUDE_TARGET (the desired attitude is in
#: CTL[34..36]), ATTITUDE_QUATERNION (= ATTITUDE), NAMED_VALUE_FLOAT U1..U4 (= CTL[0..3]), SERVO_OUTPUT_RAW,
#: GPS_RAW_INT, VFR_HUD. With ``--connect`` they are set back to their defaults after each law, also after
#: Ctrl+C.
QUIET_STREAMS: dict[str, int] = {"ATTITUDE_TARGET": 83, "ATTITUDE_QUATERNION": 31, "NAMED_VALUE_FLOAT": 251,
                                 "SERVO_OUTPUT_RAW": 36, "GPS_RAW_INT": 24, "VFR_HUD": 74}


@dataclass(frozen=True)
class Config:
    """What ``gcs experiment`` flies (units: m ENU, m/s, s of vehicle time)."""

    laws: tuple[str, ...]
    objective_enu_m: tuple[float, float, float]
    gust_min_m_s: float
    gust_max_m_s: float
    duration_s: float
    speed: float
    seed: int
    out: Path
    connect: str | None = None
    gust_from_deg: float = GUST_FROM_DEG
    preset: str = DEFAULT_PRESET  # a preset name or the absolute path of a preset file (not with connect)
    #: the vehicle runs our laws (CTL_LAW); False for one that does not (``probe``): then ``laws`` is its label
    own_law: bool = True
    #: the MAVLink 2 signing key of the link (and of the vehicles started): 32 bytes, or None (unsigned)
    signing_key: bytes | None = field(default=None, repr=False)


@dataclass
class LawResult:
    """The outcome of one law's flight; ``timeline`` holds vehicle boot times (s) of the phases."""

    law: str
    file: Path
    status: str = "pending"  # ok | failed | interrupted
    error: str | None = None
    law_set: bool = False
    vehicle_log: Path | None = None
    timeline: dict[str, float] = field(default_factory=dict)
    hover: dict[str, Any] | None = None  # filled in by the scoring (gcs.experiment.table)
    link: dict[str, Any] | None = None  # the vehicle source's received / lost / loss_fraction (scoring)
    warnings: list[str] = field(default_factory=list)
    settled_by: str | None = None  # "radius" | "still" (gcs.experiment.settle), None if it never settled
    settled_off_m: float | None = None  # the 1-s mean position's distance to the objective when it settled
    signing: dict[str, Any] | None = None  # the recording's signing figures (gcs.analysis.signing), scoring


class ProgressLike(Protocol):
    def phase(self, law: str, phase: str, detail: str = "") -> None: ...
    def attach(self, law: str, telemetry: Telemetry | None) -> None: ...
    def done(self, result: LawResult) -> None: ...


# ---------------------------------------------------------------------------------------------- process

# ---------------------------------------------------------------------------------------------- flight

async def _set_law(v: Any, law: str, *, optional: bool) -> bool:
    from gcs.client import ParamError

    if optional:
        try:
            await v.get_param("CTL_LAW")
        except ParamError:
            v.record_event("experiment", {"law": law, "phase": "law", "skipped": "no CTL_LAW parameter"})
            return False
    try:
        await v.set_law(law)
    except ParamError as exc:
        raise FlightError("law", str(exc)) from None
    loop = asyncio.get_running_loop()
    deadline = loop.time() + LAW_CONFIRM_S
    while loop.time() < deadline:  # CTL[Ctl.LAW] is the law the vehicle actually runs
        ctl = v.state.ctl
        if ctl is None and loop.time() > deadline - LAW_CONFIRM_S / 2:
            return True  # this vehicle does not stream CTL: the parameter's echo is all we get
        if ctl_law(ctl) == law:
            return True
        await asyncio.sleep(0.02)
    ctl = v.state.ctl
    shown = f"{ctl[Ctl.LAW]:g}" if ctl is not None and len(ctl) > Ctl.LAW else "?"
    raise FlightError("law", f"CTL still reports law {shown} {LAW_CONFIRM_S:g} s after setting {law}")


async def _command(phase: str, v: Any, coro: Any) -> None:
    from gcs.client import CommandError

    try:
        await coro
    except CommandError as exc:
        await asyncio.sleep(0.05)  # the STATUSTEXT saying why follows the ACK
        raise FlightError(phase, denied_reason(v, exc)) from None


async def quiet_streams(v: Any, *, off: bool) -> None:
    """QUIET_STREAMS off (or back to their defaults); a vehicle that refuses keeps sending them."""
    from gcs.client import GcsError

    for msg_id in QUIET_STREAMS.values():
        with contextlib.suppress(GcsError):
            await v.set_message_rate(msg_id, -1.0 if off else 0.0)


async def fly(v: Any, cfg: Config, result: LawResult, progress: ProgressLike, tel: Telemetry) -> None:
    """The phases law .. land on a connected vehicle; fills ``result.timeline`` (vehicle boot s)."""
    law, obj = result.law, cfg.objective_enu_m

    def phase(name: str, detail: str = "") -> None:
        progress.phase(law, name, detail)
        v.record_event("experiment", {"law": law, "phase": name})

    def mark(name: str) -> float:
        t = float(tel.t_s) if tel.t_s is not None else math.nan
        result.timeline[name] = t
        return t

    await tel.first_sample("connect")
    await quiet_streams(v, off=True)
    if cfg.own_law:
        phase("law")
        result.law_set = await _set_law(v, law, optional=cfg.connect is not None)
        mark("law")

    phase("arm")
    v.set_objective(*obj)
    await wait_home(v)
    await wait_ready(v)
    await arm(v, lambda detail: progress.phase(law, "arm", detail))
    mark("armed")

    phase("takeoff", f"to {obj[2]:g} m")
    try:
        await _command("takeoff", v, v.takeoff(obj[2]))
    except FlightError:
        # a lost ACK: the retry came after the vehicle's dedupe window (which counts vehicle time, so at
        # 10x it is 0.3 s of wall time) and was refused because the first one is already climbing
        if not (v.state.armed and v.state.landed_state in ("TAKEOFF", "IN_AIR")):
            raise
        v.record_event("experiment", {"law": law, "phase": "takeoff", "note": "ACK lost, vehicle climbing"})
    mark("takeoff")
    await tel.wait_until("takeoff", lambda: v.state.landed_state == "IN_AIR", TAKEOFF_TIMEOUT_S, "in the air")
    mark("airborne")

    phase("goto", "({:g}, {:g}, {:g}) m".format(*obj))
    await _command("goto", v, v.goto(*obj))
    tel.track(obj)
    t_goto = mark("goto")
    phase("settle")
    await tel.wait_until("settle", lambda: tel.settled, SETTLE_TIMEOUT_S, "settled")
    t_settled = mark("settled")
    result.settled_by = tel.rule.settled_by
    result.settled_off_m = round(tel.rule.mean_distance_m, 4)
    how = (f"within {RADIUS_M:g} m" if result.settled_by == "radius" else
           f"held still (within {STILL_M:g} m for {HOLD_S:g} s) {result.settled_off_m:.2f} m off")
    progress.phase(law, "settle", f"settled {t_settled - t_goto:.1f} s after the goto, {how}")

    phase("gust", f"{cfg.gust_min_m_s:g}-{cfg.gust_max_m_s:g} m/s from {cfg.gust_from_deg:g}° for "
                  f"{cfg.duration_s:g} s")
    await _command("gust", v, v.gust(cfg.gust_min_m_s, cfg.gust_max_m_s, cfg.gust_from_deg, cfg.duration_s))
    t_gust = mark("gust_start")
    result.timeline["gust_end"] = t_gust + cfg.duration_s
    await tel.wait_until("gust", lambda: tel.t_s >= t_gust + cfg.duration_s + GUST_MARGIN_S,
                         cfg.duration_s + GUST_MARGIN_S + 5.0, "through the gust")

    phase("land")
    if cfg.connect is None:
        await _command("land", v, v.land())
    else:  # the laws share this vehicle: come home, so that the next law starts where a fresh vehicle does
        await _command("land", v, v.rtl())
    mark("land")
    await tel.wait_until("land", lambda: v.state.landed_state == "ON_GROUND" and not v.state.armed,
                         LAND_TIMEOUT_S, "landed and disarmed")
    mark("landed")


async def _connect(url: str, rec: Any, sim: SimVehicle | None, signing_key: bytes | None = None) -> Any:
    """``Vehicle.connect`` (bounded by CONNECT_TIMEOUT_S); with our own vehicle process also watched: if it exits
    first the wait ends at once, with :class:`VehicleRefused` for exit status 2 (its one-line error) and a
    FlightError otherwise."""
    from gcs.client import GcsError, Vehicle

    task = asyncio.ensure_future(Vehicle.connect(url, recorder=rec, timeout_s=CONNECT_TIMEOUT_S,
                                                 signing_key=signing_key))
    try:
        while not task.done():
            if sim is not None and sim.returncode is not None:
                if sim.returncode == EXIT_USAGE:
                    raise VehicleRefused(sim.last_log_line() or f"sim-vehicle exited with status {EXIT_USAGE}")
                raise FlightError("start", sim.exit_reason() or "sim-vehicle exited")
            await asyncio.wait({task}, timeout=POLL_S)
        return task.result()
    except GcsError as exc:
        raise FlightError("connect", (sim.exit_reason() if sim else None) or str(exc)) from None
    finally:
        if not task.done():  # the vehicle exited, or Ctrl+C: the connect attempt closes its transport
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)


async def fly_law(cfg: Config, law: str, progress: ProgressLike, results: list[LawResult], *,
                  first: bool = False) -> LawResult:
    """One law, start to finish: vehicle process, recording, flight. Never raises for a failed flight;
    on cancellation (Ctrl+C) stops everything, marks the result interrupted and re-raises. ``first`` (no law
    flew before): a vehicle that refuses its arguments raises :class:`VehicleRefused`, with this law's
    recording and vehicle log removed (nothing was flown); on a later law it fails that law only."""
    from gcs.client import GcsError
    from gcs.recorder import Recorder

    path = cfg.out / f"{law}.mcap"
    result = LawResult(law=law, file=path)
    results.append(result)
    sim: SimVehicle | None = None
    rec = v = tel = None
    refused = False
    try:
        rec = Recorder(path)  # written in place from its first message
        if cfg.connect is None:
            sim = SimVehicle(speed=cfg.speed, log_path=cfg.out / f"{law}-sim-vehicle.log",
                             extra_args=["--preset", cfg.preset, "--seed", str(cfg.seed)],
                             signing_key=cfg.signing_key)
            result.vehicle_log = sim.log_path
            sim.start()
            progress.phase(law, "start", f"sim-vehicle pid {sim.pid} on udp 127.0.0.1:{sim.port}")
            url = sim.url
        else:
            url = cfg.connect
        progress.phase(law, "connect", url)
        try:
            v = await _connect(url, rec, sim, cfg.signing_key)
        except VehicleRefused as exc:
            if first:
                refused = True
                raise
            raise FlightError("start", f"sim-vehicle refused its arguments: {exc}") from None
        tel = Telemetry(v, dead=(sim.exit_reason if sim else lambda: None))
        progress.attach(law, tel)
        await fly(v, cfg, result, progress, tel)
        result.status = "ok"
    except FlightError as exc:
        result.status, result.error = "failed", str(exc)
    except (GcsError, OSError) as exc:
        result.status, result.error = "failed", f"{type(exc).__name__}: {exc}"
    except asyncio.CancelledError:
        result.status, result.error = "interrupted", "interrupted (Ctrl+C)"
        raise
    finally:
        if tel is not None:  # stays attached: the display keeps its last vehicle time and distance
            await tel.close()
        if v is not None:
            if result.status != "ok":
                v.record_event("experiment", {"law": law, "phase": result.status, "error": result.error})
            if cfg.connect is not None:  # not our vehicle: its streams back as we found them, also on Ctrl+C
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(quiet_streams(v, off=False),
                                           RESTORE_INTERRUPTED_S if result.status == "interrupted" else 5.0)
            await v.close()
        if rec is not None:
            rec.close()
        if sim is not None:
            sim.stop()
        if refused:  # nothing flew: the empty recording and the log (its one line is the error) are not kept
            result.status, result.error = "failed", "the vehicle refused its arguments"
            for p in (path, result.vehicle_log):
                if p is not None:
                    p.unlink(missing_ok=True)
        else:
            progress.done(result)
    return result


async def run_experiment(cfg: Config, progress: ProgressLike, results: list[LawResult]) -> list[LawResult]:
    """Every law in turn (``results`` is filled as they go, so a caller still has them after Ctrl+C).

    SIGINT (in the main thread) cancels this task and sets ``INTERRUPT``; it then ends in
    asyncio.CancelledError, which ``gcs experiment`` reports as interrupted (exit 130). A second SIGINT
    stops the vehicles and exits at once."""
    loop = asyncio.get_running_loop()
    task = asyncio.current_task()
    INTERRUPT.clear()

    def on_sigint() -> None:
        if INTERRUPT.is_set():
            stop_all()
            os._exit(130)
        INTERRUPT.set()
        if task is not None:
            task.cancel()

    handled = False
    with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):  # not the main thread / no signals
        loop.add_signal_handler(signal.SIGINT, on_sigint)
        handled = True
    try:
        if cfg.connect is not None and cfg.own_law:
            label = await probe(cfg.connect, cfg.signing_key)
            if label is not None:  # not our vehicle: it flies its own controller, once, under its own name
                progress.phase(label, "connect", f"{cfg.connect}: no CTL_LAW parameter, so it runs its own "
                               f"controller: flown once as {label!r} (--laws {','.join(cfg.laws)} not used)")
                cfg = dataclasses.replace(cfg, laws=(label,), own_law=False)
        for k, law in enumerate(cfg.laws):
            await fly_law(cfg, law, progress, results, first=k == 0)
    finally:
        stop_all()
        if handled:
            loop.remove_signal_handler(signal.SIGINT)
    return results
