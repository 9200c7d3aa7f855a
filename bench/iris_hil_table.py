"""ASTRL against PX4's own controller on the same plant: the "Iris through the HIL bridge" table.

Every row flies Experiment I (`gcs experiment --connect`, its default flags: objective (1, 1, 1) m, gust 3-5 m/s
from 225° for 25 s) on a fresh `sim-vehicle hil --airframe iris --seed S` for each seed S, so every row meets the
same plant, the same sensor models and the same seeds:

- ``px4``: real PX4 SITL (``PX4_BUILD``; airframe 10016 ``none_iris``, stock parameters), its multicopter
  position/attitude/rate controllers on its EKF2.
- ``<law> (estimator)``: our autopilot, ``sim-vehicle autopilot --airframe iris --state estimator --law LAW
  --preset PRESET``, on our own estimator (IMU, magnetometer, barometer, GPS), as PX4 flies on its EKF.
- ``astrl (ground truth)``: the same with ``--state truth`` (HIL_STATE_QUATERNION), a reference only.

The score is each vehicle's own ``rms_3d_m`` over the gust window from its LOCAL_POSITION_NED, i.e. how well the
controller holds *its estimate* at the objective: the GPS's slow error (0.3 m per axis, the same for every row
at a seed) moves the true position of every GPS-flown row alike and is not a controller's doing. Per row: n,
mean, the 95 % CI of the mean (Student t), and each seed's figure.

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
        entries = json.loads(doc_path.read_text())["laws"]
        return next(iter(entries.values()))
    finally:
        if fc is not None:
            _stop(fc, signal.SIGINT)
        _stop(bridge)


def _ci95(xs: list[float]) -> tuple[float, float] | None:
    if len(xs) < 2:
        return None
    from scipy import stats

    m = sum(xs) / len(xs)
    s = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1))
    h = float(stats.t.ppf(0.975, len(xs) - 1)) * s / math.sqrt(len(xs))
    return (m - h, m + h)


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
                                 "rms_3d_m": h.get("rms_3d_m"), "max_abs_m": h.get("max_abs_m"),
                                 "settled_by": r.get("settled_by"), "settled_off_m": r.get("settled_off_m"),
                                 "loss": (r.get("link") or {}).get("loss_fraction")})
            print(f"[{time.monotonic() - t0:6.0f} s] seed {seed} {row:22s} {r.get('status')} "
                  f"rms_3d_m={h.get('rms_3d_m')} settled_by={r.get('settled_by')}", file=sys.stderr, flush=True)
    table = []
    for row in rows:
        xs = [x["rms_3d_m"] for x in results[row] if x["status"] == "ok" and x["rms_3d_m"] is not None]
        ci = _ci95(xs)
        table.append({"row": row, "n": len(xs), "flights": len(results[row]),
                      "mean_rms_3d_m": sum(xs) / len(xs) if xs else None, "ci95": ci,
                      "per_seed": results[row]})
    print(f"\nIris through the HIL bridge: Experiment I, seeds {a}:{b}, preset {args.preset or 'default'}")
    print(f"{'row':24s} {'n':>3s} {'mean rms_3d_m':>14s} {'95 % CI':>20s}  per seed")
    for t in table:
        ci = "—" if t["ci95"] is None else f"[{t['ci95'][0]:.4f}, {t['ci95'][1]:.4f}]"
        mean = "—" if t["mean_rms_3d_m"] is None else f"{t['mean_rms_3d_m']:.4f}"
        per = " ".join("fail" if x["rms_3d_m"] is None else f"{x['rms_3d_m']:.4f}" for x in t["per_seed"])
        print(f"{t['row']:24s} {t['n']:3d}/{t['flights']:<2d} {mean:>11s} {ci:>20s}  {per}")
    (args.out / "iris_hil_table.json").write_text(json.dumps(
        {"seeds": [a, b], "preset": args.preset, "wall_s": round(time.monotonic() - t0, 1), "rows": table},
        indent=2) + "\n")
    print(f"wrote {args.out / 'iris_hil_table.json'} ({time.monotonic() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
