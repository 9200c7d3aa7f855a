"""The vehicle's flight code never waits for numba: the plain-Python path, the background switch, uncached installs."""

from __future__ import annotations

import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from controllers import _jit
from link.command import CommandRequest
from link.dialect import mav
from sim_vehicle.vehicle.core import Vehicle, VehicleConfig

ROOT = Path(__file__).resolve().parents[2]


def _fly(n_ticks: int, *, compiled: bool) -> np.ndarray:
    """Arm, take off and fly ``n_ticks`` periods with every background kernel forced to one path; true states."""
    saved = {k: (b.ready, b._queued) for k, b in _jit._BACKGROUND.items()}
    try:
        for b in _jit._BACKGROUND.values():
            b.ready = compiled and _jit._is_dispatcher(b.func)
            b._queued = True  # no background compilation during this flight
        v = Vehicle(VehicleConfig(seed=3))
        for cmd, params in ((mav.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,) + (0.0,) * 6),
                            (mav.MAV_CMD_NAV_TAKEOFF, (math.nan,) * 7)):
            res, _ = v.execute(CommandRequest(command=cmd, params=params, src_system=255, src_component=190,
                                              confirmation=0), 0.0)
            assert res == mav.MAV_RESULT_ACCEPTED
        xs = []
        for _ in range(n_ticks):
            v.tick(0.0)
            xs.append(np.concatenate([v.plant.x, v.autopilot.u, v.autopilot.w]))
        return np.array(xs)
    finally:
        for k, (ready, queued) in saved.items():
            _jit._BACKGROUND[k].ready, _jit._BACKGROUND[k]._queued = ready, queued


def test_plain_python_path_flies_the_same_physics_as_the_compiled_one() -> None:
    py = _fly(400, compiled=False)  # 4 s: takeoff climb and the start of the hover
    jit = _fly(400, compiled=True)
    assert py[-1, 2] > 1.5  # it did climb
    np.testing.assert_allclose(py, jit, rtol=0.0, atol=1e-12)


def test_plain_python_path_compiles_nothing() -> None:
    """In a process with an empty numba cache, the Python path of the whole flight leaves every kernel of the call
    tree uncompiled (a dispatcher's bare ``py_func`` would compile its callees on first call)."""
    code = textwrap.dedent("""
        import math
        from controllers import _jit
        from controllers import law, smc, pid
        from sim_vehicle.physics import kernel, mixer, dynamics
        from link.command import CommandRequest
        from link.dialect import mav
        from sim_vehicle.vehicle.core import Vehicle, VehicleConfig
        for b in _jit._BACKGROUND.values():
            b._queued = True  # keep the background worker out of it
        v = Vehicle(VehicleConfig())
        for cmd, p in ((400, (1.0,) + (0.0,) * 6), (22, (math.nan,) * 7)):
            v.execute(CommandRequest(command=cmd, params=p, src_system=255, src_component=190, confirmation=0), 0.0)
        for _ in range(100):
            v.tick(0.0)
        assert v.plant.x[2] > 0.05, v.plant.x
        compiled = [f"{m.__name__}.{n}" for m in (law, smc, pid, kernel, mixer, dynamics)
                    for n, d in vars(m).items() if _jit._is_dispatcher(d) and d.signatures]
        print("compiled:", compiled)
    """)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(os.environ.get("TMPDIR", "/tmp")) / f"nb-empty-{os.getpid()}"),
           "PYTHONPATH": str(ROOT)}
    try:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env,
                           check=False)
    finally:
        shutil.rmtree(env["NUMBA_CACHE_DIR"], ignore_errors=True)
    assert r.returncode == 0, r.stderr
    assert "compiled: []" in r.stdout, r.stdout


@_jit.njit
def _square_sum(a: np.ndarray) -> float:
    s = 0.0
    for v in a:
        s += v * v
    return s


def test_background_runs_python_until_compiled_then_the_compiled_code() -> None:
    k = _jit.Background(_square_sum)
    a = np.arange(5.0)
    assert not k.ready
    assert k(a) == 30.0  # plain Python, compilation queued on the worker
    assert _jit.wait_compiled(300.0)
    assert k.ready and not k.failed and k.compile_s is not None
    assert k(a) == 30.0
    assert _square_sum.signatures  # the worker compiled the real dispatcher


def _readonly_tree(tmp: Path) -> Path:
    """Our packages copied where nothing can be cached: every ``__pycache__`` is a regular file (so numba's in-tree
    locator cannot create it, even as root), NUMBA_CACHE_DIR and the user cache dir are paths under a regular file."""
    tree = tmp / "site"
    for pkg in ("controllers", "sim_vehicle", "link", "gcs"):
        shutil.copytree(ROOT / pkg, tree / pkg, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    for d in [tree, *tree.rglob("*")]:
        if d.is_dir():
            (d / "__pycache__").write_text("not a directory")
    return tree


def test_readonly_install_runs_uncached_with_one_warning(tmp_path: Path) -> None:
    tree = _readonly_tree(tmp_path)
    blocker = tmp_path / "blocker"
    blocker.write_text("a file")
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": str(blocker / "numba"),
           "XDG_CACHE_HOME": str(blocker / "xdg"), "HOME": str(blocker / "home"), "PYTHONDONTWRITEBYTECODE": "1"}
    code = ("import sys; sys.argv = ['gcs', '--help']\n"
            "from gcs.cli import main\n"
            "try:\n    main()\nexcept SystemExit as e:\n    assert e.code in (0, None), e.code\n"
            "from controllers.law import control_step\n"
            "from controllers.presets import preset\n"
            "import numpy as np\n"
            "u, _, _ = control_step(0.0, np.zeros(12), np.zeros(6), np.zeros(15), preset('default', 'astrl'))\n"
            "print('U1', float(u[0]))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=env,
                       cwd=tmp_path, check=False)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Traceback" not in r.stderr, r.stderr[-3000:]
    assert r.stderr.count("compiling uncached") == 1, r.stderr[-3000:]
    assert "usage" in r.stdout.lower() and "U1 " in r.stdout


@_jit.njit
def _floor_into(a: np.ndarray, out: np.ndarray) -> None:
    out[0] += 1.0  # changed before the failure: must be undone
    out[1] = math.floor(a[0])  # Python: ValueError on NaN; numba (numpy error model): no exception


def test_background_runs_the_compiled_code_where_python_raises_and_numba_does_not() -> None:
    k = _jit.Background(_floor_into)
    out = np.zeros(2)
    k(np.array([2.5]), out)
    assert list(out) == [1.0, 2.0]  # Python path
    k(np.array([math.nan]), out)  # Python raises; the compiled code runs on the restored arguments
    assert out[0] == 2.0  # incremented once, not twice


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_vehicle_stopped_while_its_child_compiles_exits_quietly(tmp_path: Path, sig: signal.Signals) -> None:
    """A vehicle on a cold cache stopped (Ctrl+C, SIGTERM) while its compiling child runs ends that child itself: no
    'compiling in a child process failed' warning, no compilation in the exiting process, no child left over."""
    psutil = pytest.importorskip("psutil")  # a dependency of distributed
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:
        gcs.bind(("127.0.0.1", 0))
        gcs.settimeout(60.0)
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "PYTHONPATH": str(ROOT)}
        proc = subprocess.Popen([sys.executable, "-m", "sim_vehicle", "-v", "--out",
                                 f"udpout://127.0.0.1:{gcs.getsockname()[1]}"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        children: list[Any] = []
        try:
            gcs.recv(2048)  # the first frames are out: the compilation (and its child) starts now
            deadline = time.monotonic() + 60.0
            while not children and proc.poll() is None and time.monotonic() < deadline:
                children = psutil.Process(proc.pid).children()
                time.sleep(0.05)
            assert children, "the vehicle started no compiling child"
            while time.monotonic() < deadline and sum(children[0].cpu_times()[:2]) < 1.0:
                time.sleep(0.05)  # the child is well into its work (numba imported, compiling), not just forked
            proc.send_signal(sig)
            _, err = proc.communicate(timeout=60.0)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate(timeout=10.0)
        _, alive = psutil.wait_procs(children, timeout=10.0)
        for c in alive:
            c.kill()
    assert proc.returncode == 0, err
    assert not alive, "the compiling child outlived the vehicle"
    assert "run as plain Python until numba has compiled them" in err, err  # it was compiling at the signal
    assert "compiling in a child process" not in err, err
    assert "ready (compiled" not in err, err  # nothing compiled (or loaded) in the exiting vehicle
    assert "Traceback" not in err, err
