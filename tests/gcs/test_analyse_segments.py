"""``gcs analyse``'s law segments and their comparison (gcs.analysis.segments, gcs.analysis.compare) on synthetic
flights: a switch in flight scored per segment against ``hover_score`` on the same samples, one law (no table), a
segment too short to score, two files of one law each, the PARAM_VALUE fallback, bad law values, the JSON keys.
The real flight with a switch: tests/gcs/test_analyse_switch.py."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from controllers.metrics import hover_score
from gcs.analysis import analyse_file, load_flight
from gcs.analysis.compare import comparison, render_comparison
from gcs.analysis.report import render_text
from gcs.analysis.segments import MIN_SCORED_S, ctl_runs
from gcs.cli import main as gcs_main
from link.dialect import mav
from tests.cli_main import call_main
from tests.gcs.analyse_logs import SynthFlight, constant, write_flight

OBJ = (1.0, 1.0, 1.0)
SWITCH_S = 20.0  # astrl (code 2) before, tsta (1) after; the gust is 10-30 s


def _ctl(law_at: Callable[[float], float]) -> Callable[[float], list[float]]:
    """CTL samples whose U1..U4 chatter at 7 rad/s with an amplitude that differs per law, law code at [37]."""
    return lambda t: [(0.1 if law_at(t) == 2.0 else 0.3) * np.sin(7 * t)] * 4 + [0.0] * 33 + [law_at(t)]


def _pos(t: np.ndarray) -> np.ndarray:
    """0.05 m east of the objective under ASTRL, a 0.1 m sinusoid north under TSTA."""
    off = np.where((t < SWITCH_S)[:, None], [[0.05, 0.0, 0.0]], 0.0)
    off[:, 1] += np.where(t >= SWITCH_S, 0.1 * np.sin(2.0 * t), 0.0)
    return np.add(OBJ, off)


@pytest.fixture(scope="module")
def switch_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_flight(tmp_path_factory.mktemp("seg") / "switch.mcap",
                        SynthFlight(pos=_pos, ctl=_ctl(lambda t: 2.0 if t < SWITCH_S else 1.0)))


def test_each_segment_scores_like_hover_score_on_its_own_samples(switch_log: Path) -> None:
    r = analyse_file(switch_log)
    a, b = r.segments or []
    assert (a.law, b.law) == ("astrl", "tsta") and a.source == b.source == "ctl"
    assert a.t_s == [0.0, SWITCH_S] and b.t_s[0] == SWITCH_S and b.t_s[1] == pytest.approx(40.0)
    assert a.ctl_samples == 1000 and b.ctl_samples == 1001
    fl = load_flight(switch_log)
    t, p = fl.pos_t_s, fl.pos_enu_m
    w0, w1 = r.hover.window_s  # the gust: 10 to 29.98 s
    sel_a, sel_b = (t >= w0) & (t < SWITCH_S), (t >= SWITCH_S) & (t <= w1)
    want_a = hover_score(t[sel_a], p[sel_a], OBJ, window_s=(w0, SWITCH_S))
    want_b = hover_score(t[sel_b], p[sel_b], OBJ, window_s=(SWITCH_S, w1))
    assert a.hover is not None and b.hover is not None
    for got, want in ((a.hover, want_a), (b.hover, want_b)):
        assert got.to_dict() == {**want.to_dict(), "window_source": "gust"}
    assert a.samples == int(sel_a.sum()) == 500 and b.samples == int(sel_b.sum())
    assert a.hover.rms_3d_m == pytest.approx(0.05, rel=1e-5)
    assert b.hover.rms_3d_m == pytest.approx(0.1 / np.sqrt(2), rel=0.02)
    assert a.chatter_index is not None and b.chatter_index is not None
    assert b.chatter_index[0] == pytest.approx(3 * a.chatter_index[0], rel=0.02)  # amplitude 0.3 against 0.1
    # the whole-flight score is untouched by the segments: the same function over the whole window
    whole = hover_score(t, p, OBJ, window_s=(w0, w1))
    assert r.hover.rms_3d_m == pytest.approx(whole.rms_3d_m)


def test_the_comparison_pools_the_segments(switch_log: Path) -> None:
    r = analyse_file(switch_log)
    table = comparison([r])
    assert table is not None and list(table["laws"]) == ["astrl", "tsta"]
    a, b = r.segments or []
    assert a.hover is not None and b.hover is not None
    astrl, tsta = table["laws"]["astrl"], table["laws"]["tsta"]
    assert astrl["segments"] == astrl["scored"] == astrl["files"] == 1
    assert astrl["rms_3d_m"] == pytest.approx(a.hover.rms_3d_m) and tsta["rms_3d_m"] == pytest.approx(b.hover.rms_3d_m)
    assert astrl["samples"] == a.samples and astrl["scored_s"] == pytest.approx(SWITCH_S - r.hover.window_s[0])
    assert astrl["window_sources"] == ["gust"] and tsta["chatter_index"] == pytest.approx(b.chatter_index)
    text = render_comparison(table)
    assert "astrl" in text and "tsta" in text and f"{b.hover.rms_3d_m:.4f}" in text


def test_two_files_of_one_law_each_are_compared(tmp_path: Path) -> None:
    def short(name: str, off: tuple[float, float, float], code: float) -> Path:
        return write_flight(tmp_path / name, SynthFlight(pos=constant(off), duration_s=12.0, gust_s=(2.0, 10.0),
                                                         ctl=_ctl(lambda t: code)))

    f1, f2, f3 = short("a.mcap", (0.02, 0.0, 0.0), 2.0), short("b.mcap", (0.0, 0.06, 0.0), 1.0), \
        short("c.mcap", (0.0, 0.0, 0.04), 1.0)
    reports = [analyse_file(f) for f in (f1, f2, f3)]
    assert comparison(reports[:1]) is None and comparison(reports[1:]) is None  # one law: nothing to compare
    table = comparison(reports)
    assert table is not None
    assert table["laws"]["astrl"]["rms_3d_m"] == pytest.approx(0.02, rel=1e-4)
    tsta = table["laws"]["tsta"]
    assert tsta["files"] == tsta["segments"] == 2
    assert tsta["rms_3d_m"] == pytest.approx(np.sqrt((0.06**2 + 0.04**2) / 2), rel=1e-4)  # equal samples: pooled
    assert [s["file"] for s in table["segments"]] == [str(f1), str(f2), str(f3)]


def test_one_law_has_no_comparison_in_text_or_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = write_flight(tmp_path / "one.mcap", SynthFlight(pos=constant((0.02, 0.0, 0.0)), duration_s=12.0,
                                                        gust_s=(2.0, 10.0), ctl=_ctl(lambda t: 2.0)))
    code, out, _err = call_main(gcs_main, ["analyse", f], capsys)
    assert code == 0 and "law segments (1, from ctl" in out and "law comparison" not in out
    code, out, _err = call_main(gcs_main, ["analyse", f, "--json", "-"], capsys)
    doc = json.loads(out)
    assert code == 0 and list(doc) == ["files"]
    (seg,) = doc["files"][0]["segments"]
    assert seg["law"] == "astrl" and seg["hover"]["rms_3d_m"] == pytest.approx(0.02, rel=1e-4)


def test_a_segment_too_short_is_said_never_scored(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """PID for 1.5 s inside the gust: its duration is reported and no number."""
    law = lambda t: 3.0 if 8.0 <= t < 9.5 else 2.0  # noqa: E731
    f = write_flight(tmp_path / "short.mcap", SynthFlight(pos=constant((0.03, 0.0, 0.0)), duration_s=20.0,
                                                          gust_s=(2.0, 18.0), ctl=_ctl(law)))
    r = analyse_file(f)
    segs = r.segments or []
    assert [s.law for s in segs] == ["astrl", "pid", "astrl"]
    pid = segs[1]
    assert pid.t_s == pytest.approx([8.0, 9.5]) and pid.duration_s < MIN_SCORED_S
    assert pid.hover is None and pid.unscored is not None and pid.unscored.startswith("too short: 1.50 s")
    assert segs[0].hover is not None and segs[2].hover is not None
    text = render_text(r)
    assert "not scored: too short: 1.50 s and 75 position sample(s)" in text
    code, out, _err = call_main(gcs_main, ["analyse", f, "--json", "-"], capsys)
    doc = json.loads(out)
    assert doc["files"][0]["segments"][1]["hover"] is None
    laws = doc["comparison"]["laws"]
    assert laws["pid"]["scored"] == 0 and laws["pid"]["segments"] == 1 and laws["pid"]["rms_3d_m"] is None
    assert laws["astrl"]["scored"] == 2 and laws["astrl"]["rms_3d_m"] == pytest.approx(0.03, rel=1e-4)
    code, out, _err = call_main(gcs_main, ["analyse", f], capsys)
    assert "not scored: 1 segment(s) (pid 1.50 s)" in out


def test_a_segment_outside_the_window_is_not_scored(tmp_path: Path) -> None:
    law = lambda t: 0.0 if t >= 11.0 else 2.0  # noqa: E731  # CSMC after the gust (2-10 s)
    r = analyse_file(write_flight(tmp_path / "late.mcap", SynthFlight(pos=constant((0.03, 0.0, 0.0)), duration_s=12.0,
                                                                      gust_s=(2.0, 10.0), ctl=_ctl(law))))
    late = (r.segments or [])[-1]
    assert late.law == "csmc" and late.hover is None and late.window_s is None
    assert late.unscored is not None and late.unscored.startswith("outside the hover window")


def test_values_that_are_no_law_are_skipped() -> None:
    t = np.arange(10) * 0.02
    codes = np.array([2, 2, np.nan, 2, 7, 1, 1, -1, 1, 1], dtype=float)
    assert ctl_runs(t, codes) == [("astrl", 0.0, 0.1, 3), ("tsta", 0.1, 0.18, 4)]


def test_without_ctl_the_vehicles_param_value_makes_the_segment(tmp_path: Path) -> None:
    f = write_flight(tmp_path / "param.mcap", SynthFlight(pos=constant((0.03, 0.0, 0.0)), params={"CTL_LAW": 1.0},
                                                        param_types={"CTL_LAW": mav.MAV_PARAM_TYPE_INT32}))
    r = analyse_file(f)
    (seg,) = r.segments or []
    assert seg.law == "tsta" and seg.source == "param_value" and seg.ctl_samples == 0
    assert seg.hover is not None and seg.hover.rms_3d_m == pytest.approx(0.03, rel=1e-4)
    assert r.controller is None  # no CTL: the controller report stays absent as before


def test_json_keys_of_a_segment_and_the_comparison(switch_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _err = call_main(gcs_main, ["analyse", switch_log, "--json", "-"], capsys)
    doc = json.loads(out)
    assert code == 0 and list(doc) == ["files", "comparison"]
    f = doc["files"][0]
    assert list(f)[-1] == "segments"  # after the old keys, which stay as they were
    seg = f["segments"][0]
    assert list(seg) == ["law", "source", "t_s", "log_s", "duration_s", "ctl_samples", "window_s", "samples",
                         "hover", "unscored", "chatter_index", "requested_t_s"]
    assert set(seg["hover"]) == set(f["hover"])
    assert set(doc["comparison"]) == {"laws", "segments"}
    assert list(doc["comparison"]["laws"]["astrl"]) == ["segments", "scored", "files", "scored_s", "samples",
                                                        "rms_3d_m", "max_abs_m", "fraction_within_0p1",
                                                        "chatter_index", "window_sources"]
    code, out, _err = call_main(gcs_main, ["analyse", switch_log], capsys)
    assert "law comparison over the law segments" in out and "law segments (2, from ctl" in out


# ------------------------------------------------------------------ the figures' numbers

def _tone_flight(path: Path, drop_every: int = 0) -> Path:
    """U1 a 5 Hz tone of amplitude 0.2 N under ASTRL and 12 Hz under TSTA; attitude set-point 0.1, 0.2, 0.3 rad."""
    law = lambda t: 2.0 if t < 12.0 else 1.0  # noqa: E731
    ctl = lambda t: ([0.2 * np.sin(2 * np.pi * (5.0 if t < 12.0 else 12.0) * t), 0.0, 0.0, 0.0]  # noqa: E731
                     + [0.0] * 30 + [0.1, 0.2, 0.3] + [law(t)])
    return write_flight(path, SynthFlight(pos=constant((0.0, 0.0, 0.0)), duration_s=24.0, gust_s=(2.0, 22.0),
                                          ctl=ctl, drop_every=drop_every))


@pytest.fixture(scope="module")
def tone_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _tone_flight(tmp_path_factory.mktemp("tone") / "tone.mcap")


@pytest.mark.parametrize("drop_every", [0, 7])
def test_the_input_psd_finds_each_laws_tone_and_its_power(tone_log: Path, tmp_path: Path, drop_every: int) -> None:
    """Welch's PSD integrates to the tone's power (A²/2) and peaks at its frequency. With lost CTL samples (every
    7th frame dropped: 1 in 7 CTL samples, each bridged by linear interpolation and counted as a gap) the power reads
    low by what interpolation takes: a bridged sample of a tone f keeps cos(2π·f·Δt) of its amplitude, so the
    power is (1 − q·(1 − cos²(2π·f·Δt))) of the truth for a fraction q of bridged samples (README: 5 % at 5 Hz,
    15 % at 12 Hz)."""
    from gcs.analysis.plots_law import input_psd

    f = _tone_flight(tmp_path / "lossy.mcap", drop_every) if drop_every else tone_log
    spectra = input_psd(load_flight(f), analyse_file(f))
    assert [s["law"] for s in spectra] == ["astrl", "tsta"]
    for s, tone in zip(spectra, (5.0, 12.0), strict=True):
        fr, p = s["f_hz"], s["psd"][:, 0]
        assert fr[-1] == pytest.approx(25.0) and fr[int(np.argmax(p))] == pytest.approx(tone, abs=0.4)
        q = s["gaps"] / ((s["window_s"][1] - s["window_s"][0]) * 50.0)
        kept = 1.0 - q * (1.0 - np.cos(2 * np.pi * tone * 0.02) ** 2)
        assert float(np.sum(p) * (fr[1] - fr[0])) == pytest.approx(0.2**2 / 2 * kept, rel=0.02)
        assert float(np.max(s["psd"][:, 1])) < 1e-20  # U2 is constant: nothing after the mean is removed
        assert (s["gaps"] > 0) == (drop_every > 0)


def test_the_attitude_error_is_measured_minus_set_point(tone_log: Path) -> None:
    """The synthetic ATTITUDE is roll 0.1, pitch −0.2 (NED: 0.2 FLU), yaw 0.3 rad NED (ENU π/2 − 0.3); the set-point
    0.1, 0.2, 0.3 rad: roll and pitch match, yaw is off by π/2 − 0.6 rad."""
    from gcs.analysis.plots_law import attitude_errors

    f = tone_log
    errs = attitude_errors(load_flight(f), analyse_file(f))
    assert errs is not None and [law for law, _v in errs] == ["astrl", "tsta"]
    for _law, (roll, pitch, yaw) in errs:
        assert roll == pytest.approx(0.0, abs=1e-4) and pitch == pytest.approx(0.0, abs=1e-4)
        assert yaw == pytest.approx(np.degrees(np.pi / 2 - 0.6), rel=1e-4)


def test_the_new_figures_are_written_only_with_ctl(tone_log: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    f = tone_log
    code, _out, err = call_main(gcs_main, ["analyse", f, "--plot", tmp_path / "png"], capsys)
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "png").iterdir()) == [
        "tone_attitude_setpoint.png", "tone_input_psd.png", "tone_phase_plane.png", "tone_position_attitude.png",
        "tone_track_xy.png"]
    bare = write_flight(tmp_path / "bare.mcap", SynthFlight(pos=constant((0.0, 0.0, 0.0)), duration_s=12.0,
                                                            gust_s=(2.0, 10.0)))
    code, _out, err = call_main(gcs_main, ["analyse", bare, "--plot", tmp_path / "png2"], capsys)
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "png2").iterdir()) == ["bare_position_attitude.png", "bare_track_xy.png"]


def test_a_ctl_law_echo_that_cannot_be_read_makes_no_segment(tmp_path: Path) -> None:
    """A CTL_LAW PARAM_VALUE that is no law code (9, −1): no segment, no error (the rest of the report as before)."""
    for name, value, ptype in (("minus", -1.0, mav.MAV_PARAM_TYPE_INT32), ("nine", 9.0, mav.MAV_PARAM_TYPE_INT32)):
        f = write_flight(tmp_path / f"{name}.mcap", SynthFlight(pos=constant((0.03, 0.0, 0.0)), duration_s=12.0,
                                                                gust_s=(2.0, 10.0), params={"CTL_LAW": value},
                                                                param_types={"CTL_LAW": ptype}))
        r = analyse_file(f)
        assert r.segments == [] and r.hover.rms_3d_m == pytest.approx(0.03, rel=1e-4)
        assert "law segments" not in render_text(r)


def test_param_numbers_that_cannot_be_decoded_are_none() -> None:
    from gcs.analysis.segments import _param_number

    assert _param_number({"param_value": 1.401298464324817e-45, "param_type": mav.MAV_PARAM_TYPE_INT32}) == 1.0
    assert _param_number({"param_value": 1.0, "param_type": mav.MAV_PARAM_TYPE_UINT64}) is None  # not carried
    assert _param_number({"param_value": 1.0, "param_type": None}) is None
    assert _param_number({"param_value": "1", "param_type": mav.MAV_PARAM_TYPE_REAL32}) is None
