"""How long PX4 SIH's whole parameter list takes to download, as the TUI's params screen downloads it
(``ThreadedVehicle.get_all_params``: PARAM_REQUEST_LIST, missing indices re-read), idle and under CPU load.

Starts PX4 SITL airframe 10040 (SIH) itself and stops it at the end. PX4 binds fixed ports on 0.0.0.0, so run
it in a private network namespace:

    unshare -rn sh -c 'ip link set lo up && PX4_BUILD=<PX4>/build/px4_sitl_default \\
        .venv/bin/python bench/px4_params.py [--instance 1] [--repeats 5] [--hogs 2]'

Per configuration (0 hogs, then ``--hogs`` N of ``python3 -c 'while True: pass'``): ``--repeats`` downloads,
each timed from the request to the last parameter; printed: the parameter count, every time, the median, and
the loaded median over the idle one. Exit code 0 unless the bench itself broke (2: bad arguments).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from gcs.client import ThreadedVehicle  # noqa: E402

HOG = "while True: pass"


def start_px4(build: Path, instance: int, wd: Path) -> subprocess.Popen[bytes]:
    for lock in (f"/tmp/px4-sock-{instance}", f"/tmp/px4_lock-{instance}"):
        Path(lock).unlink(missing_ok=True)
    env = dict(os.environ, PX4_SYS_AUTOSTART="10040")
    return subprocess.Popen([str(build / "bin" / "px4"), "-i", str(instance), "-d", "-w", str(wd), str(build / "etc")],
                            cwd=wd, env=env, stdout=(wd / "px4.log").open("wb"), stderr=subprocess.STDOUT)


async def measure(repeats: int, hogs: list[int]) -> dict[int, tuple[int, list[float]]]:
    v = await ThreadedVehicle.connect("udpin://127.0.0.1:14550", timeout_s=60.0)
    try:
        deadline = time.monotonic() + 60.0
        while v.state.home is None:  # PX4 is up: its estimator has a home
            if time.monotonic() > deadline:
                raise RuntimeError("PX4 sent no HOME_POSITION within 60 s")
            await asyncio.sleep(0.2)
        results: dict[int, tuple[int, list[float]]] = {}
        for n in hogs:
            procs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(n)]
            try:
                await asyncio.sleep(1.0 if n else 0.0)
                times, count = [], 0
                for _ in range(repeats):
                    t0 = time.monotonic()
                    params = await v.get_all_params()
                    times.append(time.monotonic() - t0)
                    count = len(params)
                results[n] = (count, times)
                print(f"{n} hogs (load average {os.getloadavg()[0]:.1f}): {count} parameters in "
                      f"{', '.join(f'{t:.2f}' for t in times)} s; median {statistics.median(times):.2f} s", flush=True)
            finally:
                for p in procs:
                    p.kill()
                for p in procs:
                    p.wait()
        return results
    finally:
        await v.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="px4_params", description=__doc__.split("\n\n")[0])
    ap.add_argument("--instance", type=int, default=1, help="PX4 instance (px4 -i N; default 1)")
    ap.add_argument("--repeats", type=int, default=5, help="downloads per configuration (5)")
    ap.add_argument("--hogs", type=int, default=2, help="CPU hogs in the loaded configuration (2)")
    args = ap.parse_args(argv)
    build = Path(os.environ.get("PX4_BUILD", ""))
    if not (build / "bin" / "px4").is_file() or args.repeats < 1 or args.hogs < 0 or not 0 <= args.instance < 10:
        print("px4_params: error: set PX4_BUILD to a PX4 SITL build (docs/px4-sitl.md); --repeats >= 1, "
              "--hogs >= 0, --instance 0..9", file=sys.stderr)
        return 2
    print(f"px4_params: {os.cpu_count()} CPUs; PX4 SIH instance {args.instance}; configurations: 0 hogs, "
          f"{args.hogs} hogs", flush=True)
    with tempfile.TemporaryDirectory(prefix="px4-params-") as tmp:
        px4 = start_px4(build, args.instance, Path(tmp))
        try:
            results = asyncio.run(measure(args.repeats, [0, args.hogs]))
        finally:
            px4.send_signal(signal.SIGINT)
            try:
                px4.wait(timeout=15.0)
            except subprocess.TimeoutExpired:
                px4.kill()
                px4.wait()
    idle = statistics.median(results[0][1])
    loaded = statistics.median(results[args.hogs][1])
    print(f"median download: {idle:.2f} s idle, {loaded:.2f} s with {args.hogs} hogs: ratio {loaded / idle:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
