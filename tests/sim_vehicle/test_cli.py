"""``sim-vehicle reproduce`` as a user runs it: real processes, files read back; the argument checks
in-process through ``main(argv)``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sim_vehicle.cli import main
from tests.cli_main import call_main

BIN = Path(sys.executable).parent / "sim-vehicle"


def run(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(BIN), *args], capture_output=True, text=True, timeout=timeout, check=False)


def test_sim1_json_is_byte_identical_for_the_same_seed(tmp_path: Path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for path in (a, b):
        r = run("reproduce", "sim1", "--json", str(path))
        assert r.returncode == 0, r.stderr
    assert a.read_bytes() == b.read_bytes()
    doc = json.loads(a.read_text())
    assert doc["scenario"] == "sim1" and doc["seed"] == 0 and doc["preset"] == "paper-sim1"
    assert list(doc["laws"]) == ["csmc", "tsta", "astrl"]
    for m in doc["laws"].values():
        assert set(m) == {"arrival_s", "t98_s", "peak_deg", "settling_2pct_s", "settling_5pct_s", "chatter_count",
                          "chatter_amplitude"}
    assert doc["paper"]["astrl"]["settling_2pct_s"] == 4.41
    assert "settling_2pct_s" in r.stdout and "(paper 4.410)" in r.stdout


def test_sim2_json_fields_and_window(tmp_path: Path) -> None:
    out = tmp_path / "s2.json"
    r = run("reproduce", "sim2", "--law", "astrl", "--duration", "30", "--seed", "4", "--json", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    m = doc["laws"]["astrl"]
    assert doc["seed"] == 4 and doc["duration_s"] == 30.0  # exactly: steps x h, no float noise
    assert set(m) >= {"convergence_s", "rms_m", "max_tilt_deg", "u_min", "u_max", "chatter_index"}
    assert len(m["rms_m"]) == 3 and len(m["u_min"]) == 4 and len(m["chatter_index"]) == 4
    assert m["window_s"] == [pytest.approx(18.0), pytest.approx(30.0)]  # 60-100 s does not fit: the last 40 %


def test_exp1_hover_object(tmp_path: Path) -> None:
    out = tmp_path / "e1.json"
    r = run("reproduce", "exp1", "--law", "pid,astrl", "--json", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["preset"] == "default" and list(doc["laws"]) == ["pid", "astrl"]
    hover = doc["laws"]["astrl"]["hover"]
    assert set(hover) == {"rms_3d_m", "rms_m", "mean_abs_m", "max_abs_m", "steady_state_m", "time_to_within_0p1_s",
                          "fraction_within_0p1", "window_s", "objective_enu_m", "window_source"}
    assert hover["window_s"] == [5.0, pytest.approx(30.0)] and hover["rms_3d_m"] < 0.3
    assert hover["window_source"] == "given"  # the scenario's [5, 30] s window


def test_plots_are_pngs(tmp_path: Path) -> None:
    r = run("reproduce", "sim1", "--duration", "8", "--plot", str(tmp_path / "figs"))
    assert r.returncode == 0, r.stderr
    for name in ("fig4_sim1_roll.png", "fig5_sim1_input.png"):
        data = (tmp_path / "figs" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["reproduce", "sim9"], "invalid choice: 'sim9'"),
        (["reproduce", "sim1", "--law", "lqr"], "unknown law 'lqr'"),
        (["reproduce", "sim1", "--duration", "-3"], "duration must be a positive number"),
        (["reproduce", "sim1", "--duration", "nan"], "duration must be a positive number"),
        (["reproduce", "sim1", "--seed", "x"], "seed must be a non-negative integer"),
        (["reproduce", "sim1", "--preset", "fast"], "unknown preset 'fast'"),
        (["reproduce", "sim1", "--json", "/nonexistent-dir/out.json"], "cannot write JSON"),
        (["reproduce"], "the following arguments are required: scenario"),
        (["hil", "--autopilot", "udpin://127.0.0.1:4560"], "a udpin:// link cannot be used here; use tcpin:// or "
         "serial://"),  # PX4 connects to its simulator over TCP (docs/hil.md)
        (["hil", "--autopilot", "tcpout://127.0.0.1:4560"], "a tcpout:// link cannot be used here"),
        (["autopilot", "--sim", "tcpin://127.0.0.1:4560"], "a tcpin:// link cannot be used here; use tcpout:// or "
         "serial://"),
        (["autopilot", "--sim", "udpout://127.0.0.1:4560"], "a udpout:// link cannot be used here"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(args: list[str], needle: str,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = call_main(main, args, capsys)  # in-process; test_process.py runs the script itself
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert lines[0].startswith(f"sim-vehicle {args[0]}: error: "), err  # argparse's prefix, also after parsing
    assert out == ""


def test_unwritable_plot_dir(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = call_main(main, ["reproduce", "sim1", "--plot", str(blocker / "sub")], capsys)
    assert code == 2 and "cannot create plot directory" in err


def test_python_dash_m_works() -> None:
    r = subprocess.run([sys.executable, "-m", "sim_vehicle", "reproduce", "exp1", "--law", "astrl", "--duration", "6"],
                       capture_output=True, text=True, timeout=120, check=False,
                       env=os.environ | {"PYTHONPATH": str(Path(__file__).resolve().parents[2])})
    assert r.returncode == 0, r.stderr
    assert "rms_3d_m" in r.stdout


def test_reproduce_json_dash_writes_the_json_to_stdout_and_the_table_to_stderr(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    """``--json -`` is stdout (as ``gcs analyse --json -``), not a file named ``-`` (found by a new user)."""
    monkeypatch.chdir(tmp_path)
    assert main(["reproduce", "exp1", "--law", "astrl", "--duration", "0.5", "--json", "-"]) == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert doc["scenario"] == "exp1" and doc["laws"]["astrl"]["hover"]["rms_3d_m"] > 0.0
    assert "astrl" in err and not (tmp_path / "-").exists()
