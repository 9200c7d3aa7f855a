"""The ground station on a busy machine: the same flight with no CPU hogs and with N of them, side by side.

Per configuration (0 hogs, then ``--hogs`` N, each ``python3 -c 'while True: pass'``):

1. ``gcs tui --sim --record`` (Textual's headless pilot at 120x40, the app starts its own ``sim-vehicle`` at
   ``--speed 1``, as ``make run``): arm, take off, objective (1, 1, 1) Set & fly, the Experiment I gust
   (one press of "Send Experiment I", 25 s), a 20-item mission uploaded and downloaded, the parameter list,
   land. While it flies the status panel is read every 0.1 s. Printed: commands sent / answered in the
   event log, lines saying ``timed out``, how often the panel said ``LOST``, mission and parameter results,
   and from the recording (``gcs analyse --json``): frames lost, gaps > 0.5 s, COMMAND_ACKs recorded, and
   the ACK latency (COMMAND_LONG/INT sent -> its COMMAND_ACK received, log times, median and max), plus
   how far the redraw slowed down (the pacer's largest slowdown).
2. ``gcs experiment --laws astrl,tsta --duration 10`` (``--speed 10``, its default): each law's outcome
   (scored or its failure) and rms_3d_m.

Usage: python bench/under_load.py [--hogs 6] [--no-experiment] [--no-tui]
About 3 minutes per configuration. Exit code 0 unless the bench itself broke.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from gcs.client import MissionItem  # noqa: E402
from gcs.recorder import read_topics  # noqa: E402
from gcs.tui import GcsApp  # noqa: E402
from gcs.tui.flight import FlightScreen  # noqa: E402
from link.dialect import mav  # noqa: E402

GCS = Path(sys.executable).parent / "gcs"
HOG = "while True: pass"


def start_hogs(n: int) -> list[subprocess.Popen[bytes]]:
    return [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(n)]


def stop_hogs(hogs: list[subprocess.Popen[bytes]]) -> None:
    for h in hogs:
        h.kill()
    for h in hogs:
        h.wait()


def mission_items(n: int) -> list[MissionItem]:
    home_lat, home_lon = 37.2939, 126.9754
    return [MissionItem(seq=i, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=mav.MAV_CMD_NAV_WAYPOINT,
                        current=1 if i == 0 else 0, autocontinue=1, param1=0.0, param2=0.5, param3=0.0,
                        param4=float("nan"), x=int((home_lat + 1e-5 * i) * 1e7),
                        y=int((home_lon + 1e-5 * (i % 5)) * 1e7), z=2.0 + 0.1 * (i % 3),
                        mission_type=mav.MAV_MISSION_TYPE_MISSION)
            for i in range(n)]


async def _until(pilot, cond, timeout_s: float, what: str, watch) -> bool:  # noqa: ANN001
    deadline = time.monotonic() + timeout_s
    while not cond():
        watch()
        if time.monotonic() > deadline:
            print(f"    (timed out waiting for {what})", flush=True)
            return False
        await pilot.pause(0.1)
    return True


async def fly_tui(record: Path) -> dict[str, object]:
    """One flight from the TUI (see the module docstring); the figures it saw."""
    app = GcsApp(sim=True, sim_speed=1.0, record=record)
    seen = {"lost_panels": 0, "panels": 0}
    out: dict[str, object] = {}

    def status() -> str:
        try:
            return str(app.screen_stack[1].query_one("#status").render())
        except Exception:  # noqa: BLE001 - not mounted yet
            return ""

    def watch() -> None:
        text = status()
        if text.startswith("Mode"):
            seen["panels"] += 1
            seen["lost_panels"] += "Link LOST" in text

    async with app.run_test(size=(120, 40)) as pilot:
        screen = next(s for s in app.screen_stack if isinstance(s, FlightScreen))
        await _until(pilot, lambda: screen.vehicle is not None and "Mode AUTO.LOITER" in status(), 60.0,
                     "connected", watch)
        v = screen.vehicle
        await _until(pilot, lambda: v.state.home is not None, 30.0, "home", watch)
        await pilot.press("a")
        await _until(pilot, lambda: v.state.armed, 15.0, "armed", watch)
        await pilot.press("t")
        await _until(pilot, lambda: (v.state.position_enu or (0, 0, 0))[2] > 2.0, 30.0, "climb", watch)
        await pilot.press("o")
        await _until(pilot, lambda: app.screen is not screen, 5.0, "objective form", watch)
        await pilot.click("#button-go")
        await _until(pilot, lambda: any("go to" in x and x.endswith(("accepted", "timed out")) or "Error" in x
                                        for x in screen.query_one("#events").lines), 15.0, "goto", watch)
        await pilot.press("g")
        await _until(pilot, lambda: app.screen is not screen, 5.0, "gust form", watch)
        await pilot.click("#preset-0")
        t_gust = time.monotonic()
        items = mission_items(20)
        try:
            await asyncio.wait_for(v.upload_mission(items), 60.0)
            back = await asyncio.wait_for(v.download_mission(), 60.0)
            same = [(i.x, i.y, round(i.z, 3)) for i in back] == [(i.x, i.y, round(i.z, 3)) for i in items]
            out["mission_20"] = "ok" if same else "items differ"
        except Exception as exc:  # noqa: BLE001 - reported
            out["mission_20"] = f"{type(exc).__name__}: {exc}"
        try:
            params = await asyncio.wait_for(v.get_all_params(), 60.0)
            out["params"] = f"{len(params)} parameters"
        except Exception as exc:  # noqa: BLE001 - reported
            out["params"] = f"{type(exc).__name__}: {exc}"
        await _until(pilot, lambda: time.monotonic() - t_gust > 27.0, 40.0, "the gust's 25 s", watch)
        await pilot.press("l")
        await _until(pilot, lambda: v.state.landed_state == "ON_GROUND" and not v.state.armed, 60.0,
                     "landed and disarmed", watch)
        lines = list(screen.query_one("#events").lines)
        out["redraw_peak_slowdown"] = max(screen.status_pacer.peak_slowdown, screen.plot_pacer.peak_slowdown)
    sent = [x for x in lines if x.endswith("…") and not x.startswith(("connecting", "recording"))]
    answered = [x for x in lines if ": " in x and not x.startswith("[") and not x.endswith("…")]
    out.update(commands_sent=len(sent), commands_answered=len(answered),
               timed_out=sum("timed out" in x or "Timeout" in x for x in lines),
               accepted=sum(x.endswith(": accepted") for x in lines),
               lost_panels=f"{seen['lost_panels']}/{seen['panels']}")
    return out


def recording_figures(path: Path) -> dict[str, object]:
    with tempfile.TemporaryDirectory() as tmp:
        js = Path(tmp) / "a.json"
        subprocess.run([str(GCS), "analyse", str(path), "--json", str(js)], check=False,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=300)
        rep = json.loads(js.read_text())["files"][0] if js.exists() else {}
    link = rep.get("link") or {}
    src = next((s for s in link.get("sources", []) if s["sysid"] == 1 and s["compid"] == 1), {})
    topics = read_topics(path)
    acks = [(lt, m["command"]) for lt, _, m in topics.get("/mavlink/COMMAND_ACK", [])]
    sent = sorted([(lt, m["command"]) for name in ("COMMAND_LONG", "COMMAND_INT")
                   for lt, _, m in topics.get(f"/gcs/tx/{name}", [])])
    latencies = []
    for t, cmd in sent:
        later = [a for a, c in acks if c == cmd and a >= t]
        if later:
            latencies.append((min(later) - t) / 1e9)
    gaps = link.get("gaps", [])
    return {"received": src.get("received"), "lost": src.get("lost"),
            "loss_pct": None if "loss_fraction" in src and src["loss_fraction"] is None
            else 100.0 * src.get("loss_fraction", 0.0),
            "gaps_over_0p5s": len(gaps), "longest_gap_s": max((g["duration_s"] for g in gaps), default=0.0),
            "acks_recorded": len(acks), "commands_recorded": len(sent),
            "ack_latency_median_s": statistics.median(latencies) if latencies else None,
            "ack_latency_max_s": max(latencies) if latencies else None}


def run_experiment() -> dict[str, object]:
    with tempfile.TemporaryDirectory() as tmp:
        js = Path(tmp) / "e.json"
        p = subprocess.run([str(GCS), "experiment", "--laws", "astrl,tsta", "--duration", "10", "--out", tmp,
                            "--json", str(js)], capture_output=True, text=True, timeout=600)
        if not js.exists():
            return {"error": (p.stderr or p.stdout).strip().splitlines()[-1:]}
        data = json.loads(js.read_text())
    out = {}
    for name, law in (data.get("laws") or {}).items():
        hover = law.get("hover") or {}
        link = law.get("link") or {}
        loss = 100.0 * (link.get("loss_fraction") or 0.0)
        rms = f"rms_3d {hover.get('rms_3d_m', float('nan')):.3f} m"
        out[name] = f"{law.get('status')}: " + (law.get("error") or rms) + f", loss {loss:.2f} %"
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hogs", type=int, default=6, help="CPU hogs in the loaded run (6)")
    ap.add_argument("--no-experiment", action="store_true")
    ap.add_argument("--no-tui", action="store_true")
    args = ap.parse_args()
    print(f"under_load: {os.cpu_count()} CPUs; configurations: 0 hogs, {args.hogs} hogs", flush=True)
    results: dict[int, dict[str, object]] = {}
    for n in (0, args.hogs):
        hogs = start_hogs(n)
        try:
            time.sleep(2.0 if n else 0.0)
            print(f"== {n} hogs (load average {os.getloadavg()[0]:.1f})", flush=True)
            r: dict[str, object] = {}
            if not args.no_tui:
                with tempfile.TemporaryDirectory() as tmp:
                    rec = Path(tmp) / "flight.mcap"
                    r["tui"] = asyncio.run(fly_tui(rec))
                    r["recording"] = recording_figures(rec)
                print(f"  tui:       {r['tui']}", flush=True)
                print(f"  recording: {r['recording']}", flush=True)
            if not args.no_experiment:
                r["experiment"] = run_experiment()
                print(f"  experiment: {r['experiment']}", flush=True)
            r["load_average"] = os.getloadavg()[0]
            print(f"  load average at the end: {r['load_average']:.1f}", flush=True)
            results[n] = r
        finally:
            stop_hogs(hogs)
    print("side by side (0 hogs | N hogs):", flush=True)
    for section in ("tui", "recording", "experiment"):
        a, b = results[0].get(section) or {}, results[args.hogs].get(section) or {}
        for key in dict.fromkeys([*a, *b]):
            va, vb = a.get(key), b.get(key)
            fa = f"{va:.3f}" if isinstance(va, float) else str(va)
            fb = f"{vb:.3f}" if isinstance(vb, float) else str(vb)
            print(f"  {section:10s} {key:22s} {fa:>24s} | {fb}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
