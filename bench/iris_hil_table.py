"""ASTRL against PX4's own controller on the same plant: the "Iris through the HIL bridge" table.

Every row flies Experiment I (`gcs experiment --connect`, its default flags: objective (1, 1, 1) m, gust 3-5 m/s
from 225° for 25 s) on a fresh `sim-vehicle hil --airframe iris --seed S` for each seed S, so every row meets the
same plant, the same sensor models and the same seeds:

- ``px4``: real PX4 SITL (``PX4_BUILD``; airframe 10016 ``none_iris``, stock parameters), its multicopter
  position/attitude/rate controllers on its EKF2.
- ``<law> (estimator)``: our autopilot, ``sim-vehicle autopilot --airframe iris --state estimator --law LAW
  --preset PRESET``, on our own estimator (IMU, magnetometer, barometer, GPS), as PX4 flies on its EKF.
- ``astrl (ground truth)``: the same with ``--state truth`` (HIL_STATE_QUATERNION), a reference only.

Two scores per flight, both ``rms_3d_m`` over the gust window:
- *reported*: `gcs experiment`'s, from the vehicle's own LOCAL_POSITION_NED: how well the controller holds *its
  estimate* at the objective (each estimator has its own idea of where the vehicle is);
- *true*: from the bridge's ground truth (HIL_STATE_QUATERNION, 10 Hz on the ground-station link), against the
  vehicle's own home (its HOME_POSITION, where it believes it took off) + (1, 1) m east, north, and 1 m above the
  ground it took off from (both fly a barometric height from their start; PX4's home *altitude* is a GPS
  altitude, 0.38 m off on seed 0, which its height never follows), with the gust window from
  the bridge's WIND_COV (both on the bridge's clock): where the vehicle really was against the point it was
  asked to hold. PX4 sets home from a GPS fix; our autopilot from ``--home`` (the bridge's home) unless its first
  fix is 1 km away, so its home carries no GPS error: the true point is taken from each vehicle's HOME_POSITION so
  that this difference does not count. The GPS's slow error since then (0.3 m per axis, the same realisation for
  every row at a seed) is in every GPS-flown row.
Per row: n, mean, the 95 % CI of the mean (Student t), and each seed's figure.

PX4 binds fixed ports on 0.0.0.0, so the script re-runs itself in a private network namespace (``unshare -rn``).

Usage: PYTHONPATH=. python bench/iris_hil_table.py --preset FILE [--seeds 0:5] [--laws astrl,pid,tsta,csmc]
       [--out DIR] [--no-px4]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
GCS_PORT = 14550
#: PX4's instance (-i N): its locks are /tmp/px4-sock-N and /tmp/px4_lock-N and it connects to TCP 4560 + N, so
#: a run here does not collide with another PX4 on the machine (network namespaces do not separate /tmp)
INSTANCE = int(os.environ.get("PX4_INSTANCE", "0"))


def _wait_for(path: Path, text: str, proc: subprocess.Popen[bytes], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in path.read_text(errors="replace"):
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"{path.name}: {text!r} not seen:\n{path.read_text(errors='replace')[-2000:]}")
        time.sleep(0.1)


def _stop(proc: subprocess.Popen[bytes], sig: int = signal.SIGTERM, timeout_s: float = 15.0) -> None:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def fly(row: str, seed: int, out: Path, preset: str | None) -> dict[str, Any]:
    """One Experiment I flight of ``row`` on a fresh bridge with ``seed``; the experiment's JSON entry."""
    d = out / f"{row.replace(' ', '_').replace('(', '').replace(')', '')}-seed{seed}"
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir(parents=True)
    py = sys.executable
    bridge_log = d / "hil.log"
    bridge = subprocess.Popen([py, "-m", "sim_vehicle", "hil", "--airframe", "iris", "--seed", str(seed), "--speed",
                               "0", "--autopilot", f"tcpin://127.0.0.1:{4560 + INSTANCE}",
                               "--out", f"udpout://127.0.0.1:{GCS_PORT}"], cwd=REPO,
                              stdout=bridge_log.open("wb"), stderr=subprocess.STDOUT)
    fc: subprocess.Popen[bytes] | None = None
    try:
        _wait_for(bridge_log, "sim-vehicle hil up", bridge, 60.0)
        fc_log = d / "fc.log"
        if row == "px4":
            b = Path(os.environ["PX4_BUILD"])
            for lock in (f"/tmp/px4-sock-{INSTANCE}", f"/tmp/px4_lock-{INSTANCE}"):
                Path(lock).unlink(missing_ok=True)
            (d / "px4-wd").mkdir()
            env = dict(os.environ, PX4_SIM_HOST_ADDR="127.0.0.1", PX4_SYS_AUTOSTART="10016")
            fc = subprocess.Popen([str(b / "bin" / "px4"), "-i", str(INSTANCE), "-d", "-w", str(d / "px4-wd"),
                                   str(b / "etc")], cwd=d / "px4-wd", env=env, stdout=fc_log.open("wb"),
                                  stderr=subprocess.STDOUT)
            laws: list[str] = []
        else:
            law, state = row.split(" ")[0], "truth" if "truth" in row else "estimator"
            fc = subprocess.Popen([py, "-m", "sim_vehicle", "autopilot", "--airframe", "iris", "--state", state,
                                   "--law", law, "--preset", preset or "default",
                                   "--sim", f"tcpout://127.0.0.1:{4560 + INSTANCE}",
                                   "--out", f"udpout://127.0.0.1:{GCS_PORT}"], cwd=REPO,
                                  stdout=fc_log.open("wb"), stderr=subprocess.STDOUT)
            laws = ["--laws", law]
        doc_path = d / "exp.json"
        proc = subprocess.run([py, "-m", "gcs", "experiment", "--connect", f"udpin://127.0.0.1:{GCS_PORT}", *laws,
                               "--out", str(d / "exp"), "--json", str(doc_path)], cwd=REPO, capture_output=True,
                              text=True, timeout=600)
        (d / "experiment.txt").write_text(proc.stdout + proc.stderr)
        if not doc_path.exists():
            return {"status": "failed", "error": (proc.stdout + proc.stderr)[-500:]}
        entry = dict(next(iter(json.loads(doc_path.read_text())["laws"].values())))
        entry["true_rms_3d_m"] = true_score(Path(entry["file"])) if entry.get("status") == "ok" else None
        return entry
    finally:
        if fc is not None:
            _stop(fc, signal.SIGINT)
        _stop(bridge)


def true_score(mcap_path: Path) -> float | None:
    """rms_3d_m of the bridge's ground truth against the vehicle's home + (1, 1) m, 1 m up, over the gust window of
    the bridge's WIND_COV (module docstring); None without ground truth or a HOME_POSITION in the file."""
    import numpy as np
    from mcap.reader import make_reader

    from controllers.metrics import hover_score
    from link.frames import DEFAULT_HOME, geodetic_to_enu
    from link.profile import BRIDGE_COMPID

    t, pos, wt, ws = [], [], [], []
    home: tuple[float, float, float] | None = None
    topics = ["/mavlink/HIL_STATE_QUATERNION", "/mavlink/WIND_COV", "/mavlink/HOME_POSITION"]
    with mcap_path.open("rb") as f:
        for _, ch, msg in make_reader(f).iter_messages(topics=topics):
            d = json.loads(msg.data)
            if ch.topic.endswith("HOME_POSITION"):
                if d.get("_compid") == 1:  # the vehicle's home, the last one before the flight counts
                    home = (d["latitude"] * 1e-7, d["longitude"] * 1e-7, d["altitude"] * 1e-3)
                continue
            if d.get("_compid") != BRIDGE_COMPID:
                continue
            if ch.topic.endswith("WIND_COV"):
                wt.append(d["time_usec"] * 1e-6)
                ws.append(math.hypot(d["wind_x"], d["wind_y"]))
            else:
                t.append(d["time_usec"] * 1e-6)
                pos.append(geodetic_to_enu(d["lat"] * 1e-7, d["lon"] * 1e-7, d["alt"] * 1e-3, DEFAULT_HOME))
    if not t or home is None:
        return None
    h = geodetic_to_enu(*home, DEFAULT_HOME)
    objective = (float(h[0]) + 1.0, float(h[1]) + 1.0, 1.0)  # height: above the ground it took off from
    return hover_score(np.array(t), np.array(pos), objective, wind_t_s=np.array(wt),
                       wind_h_speed_m_s=np.array(ws)).rms_3d_m


def _ci95(xs: list[float]) -> tuple[float, float] | None:
    if len(xs) < 2:
        return None
    from scipy import stats

    m = sum(xs) / len(xs)
    s = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1))
    h = float(stats.t.ppf(0.975, len(xs) - 1)) * s / math.sqrt(len(xs))
    return (m - h, m + h)


def paired_against(table: list[dict[str, Any]], base: str = "px4") -> list[dict[str, Any]]:
    """Per row, the seed-by-seed difference ``row - base`` of both scores (the seeds flown ok by both): n,
    mean and its 95 % CI. Paired, because the seed's GPS error (the same for both) dominates the true score."""
    rows = {t["row"]: t for t in table}
    if base not in rows:
        return []
    by_seed = {x["seed"]: x for x in rows[base]["per_seed"] if x["status"] == "ok"}
    out = []
    for t in table:
        if t["row"] == base:
            continue
        entry: dict[str, Any] = {"row": t["row"], "against": base}
        for key in ("rms_3d_m", "true_rms_3d_m"):
            d = [x[key] - by_seed[x["seed"]][key] for x in t["per_seed"]
                 if x["status"] == "ok" and x["seed"] in by_seed and x[key] is not None
                 and by_seed[x["seed"]][key] is not None]
            entry[key] = {"n": len(d), "mean": sum(d) / len(d) if d else None, "ci95": _ci95(d)}
        out.append(entry)
    return out


def print_paired(paired: list[dict[str, Any]]) -> None:
    if not paired:
        return
    print(f"\npaired, seed by seed: row - {paired[0]['against']} (negative: the row holds the objective better)")
    for e in paired:
        cells = []
        for key in ("rms_3d_m", "true_rms_3d_m"):
            v = e[key]
            ci = "—" if v["ci95"] is None else f"[{v['ci95'][0]:+.4f}, {v['ci95'][1]:+.4f}]"
            cells.append(f"{'—' if v['mean'] is None else format(v['mean'], '+.4f'):>8s} {ci:>20s} (n {v['n']})")
        print(f"{e['row']:22s} reported {cells[0]}   true {cells[1]}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default=None, help="our laws' gains for the Iris (a `sim-vehicle tune` preset.json)")
    ap.add_argument("--seeds", default="0:5", help="bridge seeds A:B (default 0:5)")
    ap.add_argument("--laws", default="astrl,pid,tsta,csmc")
    ap.add_argument("--out", type=Path, default=Path("iris_hil"))
    ap.add_argument("--no-px4", action="store_true", help="leave out the PX4 row")
    ap.add_argument("--no-truth", action="store_true", help="leave out the ground-truth ASTRL row")
    args = ap.parse_args()
    if os.environ.get("PX4_NETNS") != "1":  # PX4 and the bridge bind fixed ports: a private network namespace
        cmd = f"ip link set lo up && PX4_NETNS=1 exec {sys.executable} {' '.join(map(str, sys.argv))}"
        return subprocess.call(["unshare", "-rn", "sh", "-c", cmd], env=dict(os.environ, PYTHONPATH=str(REPO)))
    a, b = (int(x) for x in args.seeds.split(":"))
    rows = [] if args.no_px4 or not os.environ.get("PX4_BUILD") else ["px4"]
    rows += [f"{law} (estimator)" for law in args.laws.split(",")]
    rows += [] if args.no_truth else ["astrl (ground truth)"]
    args.out.mkdir(parents=True, exist_ok=True)
    results: dict[str, list[dict[str, Any]]] = {r: [] for r in rows}
    t0 = time.monotonic()
    for seed in range(a, b):
        for row in rows:
            r = fly(row, seed, args.out, args.preset)
            h = r.get("hover") or {}
            results[row].append({"seed": seed, "status": r.get("status"), "error": r.get("error"),
                                 "rms_3d_m": h.get("rms_3d_m"), "true_rms_3d_m": r.get("true_rms_3d_m"),
                                 "max_abs_m": h.get("max_abs_m"),
                                 "settled_by": r.get("settled_by"), "settled_off_m": r.get("settled_off_m"),
                                 "loss": (r.get("link") or {}).get("loss_fraction")})
            print(f"[{time.monotonic() - t0:6.0f} s] seed {seed} {row:22s} {r.get('status')} "
                  f"rms_3d_m={h.get('rms_3d_m')} true={r.get('true_rms_3d_m')} settled_by={r.get('settled_by')}",
                  file=sys.stderr, flush=True)
    table = []
    for row in rows:
        ok = [x for x in results[row] if x["status"] == "ok" and x["rms_3d_m"] is not None]
        entry: dict[str, Any] = {"row": row, "flights": len(results[row]), "per_seed": results[row]}
        for key in ("rms_3d_m", "true_rms_3d_m"):
            xs = [x[key] for x in ok if x[key] is not None]
            entry[key] = {"n": len(xs), "mean": sum(xs) / len(xs) if xs else None, "ci95": _ci95(xs)}
        table.append(entry)
    print(f"\nIris through the HIL bridge: Experiment I, seeds {a}:{b}, preset {args.preset or 'default'}")
    print(f"{'row':22s} {'n':>5s} {'reported':>9s} {'95 % CI':>18s} {'true':>9s} {'95 % CI':>18s}  "
          "per seed (reported/true)")

    def cell(v: dict[str, Any]) -> str:
        ci = "—" if v["ci95"] is None else f"[{v['ci95'][0]:.4f}, {v['ci95'][1]:.4f}]"
        return f"{'—' if v['mean'] is None else format(v['mean'], '.4f'):>9s} {ci:>18s}"

    for t in table:
        per = " ".join("fail" if x["rms_3d_m"] is None else
                       f"{x['rms_3d_m']:.3f}/{'—' if x['true_rms_3d_m'] is None else format(x['true_rms_3d_m'], '.3f')}"
                       for x in t["per_seed"])
        print(f"{t['row']:22s} {t['rms_3d_m']['n']:2d}/{t['flights']:<2d} {cell(t['rms_3d_m'])} "
              f"{cell(t['true_rms_3d_m'])}  {per}")
    paired = paired_against(table)
    print_paired(paired)
    (args.out / "iris_hil_table.json").write_text(json.dumps(
        {"seeds": [a, b], "preset": args.preset, "wall_s": round(time.monotonic() - t0, 1), "rows": table,
         "paired": paired}, indent=2) + "\n")
    print(f"wrote {args.out / 'iris_hil_table.json'} ({time.monotonic() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
