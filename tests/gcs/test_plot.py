"""``gcs plot`` on a recorded flight (tests/gcs/analyse_logs.py's synthetic recording: known values, modes and an
objective event), in-process through ``gcs.cli.main``: names, series, units, modes, events, the terminal and PNG
outputs; bad input gets one line and exit 2; a truncated file is plotted from what was read and says so."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gcs.cli import main
from gcs.plot.series import PlotError, field_names, load, parse_spec
from tests.gcs.analyse_logs import LOITER, MISSION_MODE, RATE_HZ, SynthFlight, write_flight


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    f = SynthFlight(pos=lambda t: np.stack([np.sin(t / 3), np.cos(t / 5), 1 + 0 * t], axis=1), duration_s=12.0,
                    gust_s=(4.0, 8.0), objectives=[(1.0, 1.0, 1.0)], ctl=lambda t: [math.sin(t), 2.0, 3.0, 4.0],
                    modes=lambda t: (LOITER, t >= 3) if t < 6 else (MISSION_MODE, True))
    return write_flight(tmp_path_factory.mktemp("plot") / "flight.mcap", f)


def _run(capsys: pytest.CaptureFixture[str], *args: str | Path) -> tuple[int, str, str]:
    code = main(["plot", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def test_names_parse() -> None:
    s = parse_spec("DEBUG_FLOAT_ARRAY[CTL].data[3]")
    assert (s.topic, s.name_filter, s.path, s.field) == ("/mavlink/DEBUG_FLOAT_ARRAY", "CTL", (("data", (3,)),),
                                                          "data[3]")
    s = parse_spec("/gcs/pose.pose.position.x")
    assert s.topic == "/gcs/pose" and s.path == (("pose", ()), ("position", ()), ("x", ()))
    assert parse_spec("/gcs/tx/COMMAND_LONG.param1").topic == "/gcs/tx/COMMAND_LONG"
    for bad in ("ATTITUDE", "ATTITUDE.", ".roll", "ATTITUDE.roll[x]", "ATT ITUDE.roll", "A.b..c"):
        with pytest.raises(PlotError):
            parse_spec(bad)
    assert field_names({"_sysid": 1, "roll": 0.1, "data": [1, 2, 3], "name": "CTL", "q": [None],
                        "pose": {"position": {"x": 1}}}) == ["roll", "data[0..2]", "q[0]", "pose.position.x"]


def test_series_modes_and_events_from_the_recording(flight: Path) -> None:
    specs = [parse_spec(n) for n in ("ATTITUDE.roll", "DEBUG_FLOAT_ARRAY[CTL].data[0]", "WIND_COV.wind_x",
                                     "LOCAL_POSITION_NED.x", "/gcs/pose.pose.position.z")]
    data = load(flight, specs)
    roll, ctl, wind, x, z = data.series
    assert roll.unit == "rad" and wind.unit == "m/s" and x.unit == "m" and z.unit == "m" and ctl.unit == ""
    assert roll.t_s.size == 12 * RATE_HZ + 1 and np.allclose(roll.values, 0.1)
    np.testing.assert_allclose(ctl.values, np.sin(ctl.t_s - ctl.t_s[0]), atol=1e-6)  # float32 on the wire
    np.testing.assert_allclose(x.values, np.cos((x.t_s - x.t_s[0]) / 5), atol=1e-6)  # x north = cos(t/5)
    assert wind.values.max() == pytest.approx(3.0) and wind.values.min() == pytest.approx(0.1)
    np.testing.assert_allclose(z.values, 1.0, atol=1e-6)
    assert [m.label for m in data.modes] == ["AUTO.LOITER", "AUTO.LOITER armed", "AUTO.MISSION armed"]
    assert [round(m.t0_s - data.modes[0].t0_s) for m in data.modes] == [0, 3, 6]
    assert [e.label for e in data.events] == ["objective"] and data.recovered is None


def test_terminal_plot_lists_modes_and_events(flight: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(capsys, flight, "ATTITUDE.roll", "WIND_COV.wind_x", "--size", "90x30")
    assert code == 0 and err == ""
    assert "ATTITUDE.roll rad" in out and "WIND_COV.wind_x m/s" in out and "\x1b[" not in out
    assert "modes: 0.0 s AUTO.LOITER, 3.0 s AUTO.LOITER armed, 6.0 s AUTO.MISSION armed" in out
    assert out.splitlines()[-1] == "events: 0.0 s objective"
    assert max(len(line) for line in out.splitlines()[:-2]) <= 90


def test_png(flight: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "out.png"
    code, out, err = _run(capsys, flight, "ATTITUDE.roll", "LOCAL_POSITION_NED.x", "--png", png)
    assert code == 0 and out == f"wrote {png}\n" and err == ""
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


@pytest.mark.parametrize(("args", "says"), [
    (["ATTITUDE.rol"], "ATTITUDE.rol: /mavlink/ATTITUDE has no numeric field 'rol'; its fields: time_boot_ms, roll,"),
    (["ATTITUDE.roll", "GPS_RAW_INT.lat"], "no topic /mavlink/GPS_RAW_INT in"),
    (["DEBUG_FLOAT_ARRAY[XYZ].data[0]"], "no /mavlink/DEBUG_FLOAT_ARRAY message is named 'XYZ'; names: CTL"),
    (["DEBUG_FLOAT_ARRAY.name"], "has no numeric field 'name'; its fields: time_usec, array_id, data[0..57]"),
    (["ATTITUDE"], "'ATTITUDE' is not TOPIC.FIELD"),
    (["ATTITUDE.roll", "--png", "/nonexistent/dir/x.png"], "--png: directory /nonexistent/dir does not exist"),
])
def test_bad_names_one_line_exit_2(flight: Path, args: list[str], says: str,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(capsys, flight, *args)
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1 and err.startswith("gcs plot: error: ") and says in err, err


def test_a_bad_option_one_line_exit_2(flight: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["plot", str(flight), "ATTITUDE.roll", "--size", "5x5"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and len(err.splitlines()) == 1 and "expected WxH" in err


def test_unknown_topic_lists_the_topics(flight: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(capsys, flight, "GPS_RAW_INT.lat")
    assert code == 2 and out == ""
    assert err.strip().endswith("it has: /gcs/events, /gcs/pose, /gcs/tf, ATTITUDE, DEBUG_FLOAT_ARRAY, HEARTBEAT, "
                                "LOCAL_POSITION_NED, WIND_COV"), err


@pytest.mark.parametrize("what", ["missing", "text", "directory", "empty"])
def test_bad_files_one_line_exit_2(what: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "f.mcap"
    if what == "text":
        path.write_text("not an mcap\n")
    elif what == "directory":
        path.mkdir()
    elif what == "empty":
        path.write_bytes(b"")
    png = tmp_path / "out.png"
    code, out, err = _run(capsys, path, "ATTITUDE.roll", "--png", png)
    assert code == 2 and out == "" and not png.exists()
    assert len(err.splitlines()) == 1 and err.startswith("gcs plot: error: "), err
    assert {"missing": "no such file", "text": "not an MCAP file", "directory": "not a regular file",
            "empty": "not an MCAP file"}[what] in err


def test_a_truncated_recording_is_plotted_from_what_was_read(flight: Path, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    cut = tmp_path / "cut.mcap"
    data = flight.read_bytes()
    cut.write_bytes(data[:len(data) * 2 // 3])
    code, out, err = _run(capsys, cut, "ATTITUDE.roll", "--size", "80x20")
    assert code == 0 and "ATTITUDE.roll rad" in out
    assert err.startswith("gcs plot: recovered: truncated or damaged file: read ") and len(err.splitlines()) == 1
    whole = load(flight, [parse_spec("ATTITUDE.roll")]).series[0].t_s.size
    part = load(cut, [parse_spec("ATTITUDE.roll")]).series[0].t_s.size
    assert 0 < part < whole


def test_the_vehicles_system_by_default_other_senders_with_at(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    from gcs.recorder import Recorder
    from link.codec import Codec
    from link.dialect import mav

    path = tmp_path / "two.mcap"
    gcs = Codec(sysid=255, compid=190)
    senders = {(1, 1): 0.1, (1, 25): 0.2, (7, 1): 0.7}  # the vehicle, its HIL bridge, a forger
    codecs = {src: Codec(sysid=src[0], compid=src[1]) for src in senders}
    with Recorder(path) as rec:
        for k in range(20):
            log_ns = 1_765_000_000_000_000_000 + k * 100_000_000
            msgs = [((7, 1), mav.MAVLink_heartbeat_message(2, 12, 0x81, 4 << 16 | 3 << 24, 4, 3))] if k == 0 else []
            msgs.append(((1, 1), mav.MAVLink_heartbeat_message(2, 12, 0x81, 4 << 16 | 3 << 24, 4, 3)))
            msgs += [(src, mav.MAVLink_attitude_message(k, roll, 0, 0, 0, 0, 0)) for src, roll in senders.items()]
            for src, m in msgs:
                for fr in gcs.decode(codecs[src].encode(m)):
                    rec.record_rx(fr, log_ns)
    data = load(path, [parse_spec("ATTITUDE.roll")])  # the forger sent one HEARTBEAT, and first: still 1
    assert [(s.label, float(s.values[0])) for s in data.series] == [
        ("ATTITUDE.roll@1:1", pytest.approx(0.1)), ("ATTITUDE.roll@1:25", pytest.approx(0.2))]
    forged = load(path, [parse_spec("ATTITUDE.roll@7")]).series
    assert len(forged) == 1 and forged[0].values[0] == pytest.approx(0.7) and forged[0].t_s.size == 20
    assert load(path, [parse_spec("ATTITUDE.roll@1:25")]).series[0].label == "ATTITUDE.roll@1:25"
    code, out, err = _run(capsys, path, "ATTITUDE.roll@9")
    assert code == 2 and out == "" and err.strip().endswith("senders: 1:1, 1:25, 7:1"), err


def test_terminal_plots_do_not_share_state(flight: Path) -> None:
    from gcs.plot import render

    two = load(flight, [parse_spec("ATTITUDE.roll"), parse_spec("WIND_COV.wind_x")])
    one = load(flight, [parse_spec("LOCAL_POSITION_NED.z")])
    panels = [render.terminal(d, 80, 20, colour=False).count("┌") for d in (two, one, two)]
    assert panels == [2, 1, 2]  # plotext's global figure kept the subplots of the call before (an IndexError)


def test_size_is_honoured_beyond_the_terminal(flight: Path, capsys: pytest.CaptureFixture[str],
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """``--size`` wider and taller than the terminal (here 80×24, as when stdout is a pipe): plotext limits a
    figure to the terminal by default, which cut every ``--size`` to 80 columns."""
    monkeypatch.setenv("COLUMNS", "80")
    monkeypatch.setenv("LINES", "24")
    code, out, err = _run(capsys, flight, "ATTITUDE.roll", "--size", "150x40")
    assert code == 0 and err == ""
    lines = out.splitlines()
    plot = lines[:next(i for i, line in enumerate(lines) if line.startswith("modes:"))]
    while plot and not plot[-1].strip():
        plot.pop()
    assert max(len(line) for line in plot) == 150
    assert len(plot) == 40 - 3  # the rows left for the modes and events lines


def test_terminal_mode_names_start_at_their_change(flight: Path) -> None:
    """Mode names are written from the time of the change on (plotext centres a text on x by default, which cut
    the name of a mode that starts at the left edge: ``O.LOITER`` for ``AUTO.LOITER``)."""
    from gcs.plot import render

    text = render.terminal(load(flight, [parse_spec("ATTITUDE.roll")]), 120, 20, colour=False)
    bottom = next(line for line in text.splitlines() if "AUTO.MISSION armed" in line)
    assert "┤AUTO.LOITER" in bottom and "AUTO.LOITER armed" in bottom
