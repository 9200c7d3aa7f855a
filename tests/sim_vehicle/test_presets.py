"""Preset files (``sim_vehicle.presets``, README "Preset files"): the written format reads back equal, the older
formats, a missing law or field keeps ``default``, every bad file is one line and exit 2 in every command that
takes ``--preset``; ``reproduce`` with a file holding a named preset's gains gives that preset's numbers byte for
byte; the vehicle flies a file's gains, also after a CTL_LAW switch. All in this process."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from controllers.params import LAW_NAMES
from controllers.presets import DEFAULT_BY_LAW, PRESET_FORMAT, preset
from link.dialect import mav
from sim_vehicle.autopilot.params import scale_to_airframe, tunings_for
from sim_vehicle.cli import main
from sim_vehicle.physics.airframes import AIRFRAMES
from sim_vehicle.presets import PresetError, load_preset, load_tunings, params_from_dict, preset_arg, write_preset
from sim_vehicle.vehicle.core import VehicleConfig
from tests.cli_main import call_main
from tests.sim_vehicle.vehicle_harness import GroundLink

ASTRL_TUNED = replace(DEFAULT_BY_LAW["astrl"], alpha=0.95, k1=(2.5, 2.5, 3.5, 0.03, 0.03, 0.002))
TSTA_TUNED = replace(DEFAULT_BY_LAW["tsta"], k1=(1.5, 1.5, 2.5, 0.025, 0.025, 0.002))
CTL_L = slice(22, 28)  # ASTRL's adaptive factors L(σ) in the CTL array (link.profile.Ctl.L)


def _tuned() -> dict:
    return load_tunings("default") | {"astrl": ASTRL_TUNED, "tsta": TSTA_TUNED}


@pytest.fixture
def tuned_file(tmp_path: Path) -> Path:
    path = tmp_path / "preset.json"
    write_preset(path, _tuned(), name="tuned-astrl", meta={"seeds": [0, 64], "metric": "rms_3d_m"})
    return path


def test_written_file_reads_back_equal_and_is_deterministic(tuned_file: Path, tmp_path: Path) -> None:
    assert load_tunings(str(tuned_file)) == _tuned()
    assert load_preset(str(tuned_file), "astrl") == ASTRL_TUNED
    doc = json.loads(tuned_file.read_text())
    assert list(doc) == ["format", "name", "airframe", "tuned", "laws"]
    assert doc["format"] == PRESET_FORMAT == "astrl-preset/1" and doc["name"] == "tuned-astrl"
    assert doc["airframe"] == "mambo" and doc["tuned"] == {"metric": "rms_3d_m", "seeds": [0, 64]}
    assert list(doc["laws"]) == list(LAW_NAMES)
    assert doc["laws"]["astrl"] == ASTRL_TUNED.to_dict()
    again = tmp_path / "again.json"  # same input, same bytes (meta in another key order)
    write_preset(again, _tuned(), name="tuned-astrl", meta={"metric": "rms_3d_m", "seeds": [0, 64]})
    assert again.read_bytes() == tuned_file.read_bytes()
    assert not list(tmp_path.glob(".*.tmp"))


def test_write_needs_every_law_and_plain_json_meta(tmp_path: Path) -> None:
    with pytest.raises(PresetError, match="no gains for pid"):
        write_preset(tmp_path / "p.json", {k: v for k, v in _tuned().items() if k != "pid"}, name="x")
    with pytest.raises(PresetError, match="not plain JSON"):
        write_preset(tmp_path / "p.json", _tuned(), name="x", meta={"score": float("nan")})
    with pytest.raises(PresetError, match="cannot write preset file"):
        write_preset(tmp_path / "no" / "p.json", _tuned(), name="x")
    assert not (tmp_path / "p.json").exists()


@pytest.mark.parametrize("layout", ["full", "laws", "plain"])
def test_the_older_formats_and_a_missing_law_or_field_keep_default(layout: str, tmp_path: Path) -> None:
    laws = {"astrl": ASTRL_TUNED.to_dict(), "tsta": {"k1": list(TSTA_TUNED.k1)}}  # tsta: one field given
    doc = {"full": {"format": PRESET_FORMAT, "name": "n", "airframe": "mambo", "tuned": {}, "laws": laws},
           "laws": {"laws": laws}, "plain": laws}[layout]
    path = tmp_path / "p.json"
    path.write_text(json.dumps(doc))
    got = load_tunings(str(path))
    assert got["astrl"] == ASTRL_TUNED
    assert got["tsta"] == TSTA_TUNED  # the other fields: default's tsta gains
    assert got["csmc"] == preset("default", "csmc") and got["pid"] == preset("default", "pid")
    assert params_from_dict(ASTRL_TUNED.to_dict(), "astrl") == ASTRL_TUNED


def test_names_are_names_and_the_law_is_the_key(tmp_path: Path) -> None:
    assert load_tunings("paper-sim1") == {law: preset("paper-sim1", law) for law in LAW_NAMES}
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"tsta": ASTRL_TUNED.to_dict()}))  # says law "astrl" inside: flies tsta
    assert load_preset(str(path), "tsta") == replace(ASTRL_TUNED, law="tsta")
    assert preset_arg(str(path)) == str(path) and preset_arg("default") == "default"


def _bad_files(tmp: Path) -> dict[str, tuple[Path, str]]:
    good = DEFAULT_BY_LAW["astrl"].to_dict()
    docs = {
        "format": ({"format": "astrl-preset/2", "laws": {}}, "format 'astrl-preset/2' is not 'astrl-preset/1'"),
        "field": ({"laws": {"astrl": good | {"k9": 1.0}}}, "astrl: unknown gain field(s) k9"),
        "model": ({"astrl": good | {"model": {"mass": 1.0}}}, "astrl: unknown model field(s) mass"),
        "type": ({"astrl": good | {"k1": [1.0, 2.0]}}, "astrl: k1 must be a list of 6 numbers"),
        "range": ({"astrl": good | {"alpha": 1.5}}, "astrl: alpha must be in the open interval (0, 1)"),
        "law": ({"astlr": good}, "unknown law(s) astlr"),
        "airframe": ({"format": PRESET_FORMAT, "airframe": "iris", "laws": {}}, "airframe 'iris'"),
        "array": ([good], "a preset is a JSON object"),
    }
    out = {}
    for key, (doc, message) in docs.items():
        (tmp / f"{key}.json").write_text(json.dumps(doc))
        out[key] = (tmp / f"{key}.json", message)
    (tmp / "json.json").write_text('{"astrl": {')
    out["json"] = (tmp / "json.json", "not JSON (Expecting")
    out["missing"] = (tmp / "missing.json", f"unknown preset '{tmp / 'missing.json'}'; choose from")
    out["directory"] = (tmp, "not a regular file")
    return out


BAD = ["format", "field", "model", "type", "range", "law", "airframe", "array", "json", "missing", "directory"]
COMMANDS = {
    "vehicle": lambda p, o: ["--preset", p],
    "reproduce": lambda p, o: ["reproduce", "exp1", "--preset", p, "--json", o / "r.json"],
    "autopilot": lambda p, o: ["autopilot", "--preset", p],
    "campaign": lambda p, o: ["campaign", "exp1", "--laws", "astrl", "--seeds", "0:1", "--preset", p,
                              "--workers", "0", "--out", o / "camp"],
}


@pytest.mark.parametrize("bad", BAD)
def test_a_bad_preset_is_one_line_and_exit_2_in_every_command(bad: str, tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    path, message = _bad_files(tmp_path)[bad]
    with pytest.raises(PresetError, match="^[^\n]+$") as exc:
        load_tunings(str(path))
    assert message in str(exc.value)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    for command, argv in COMMANDS.items():
        code, out, err = call_main(main, argv(str(path), out_dir), capsys)
        assert code == 2, (command, out, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "error: argument --preset: " in lines[0] and message in lines[0], (command, err)
        assert out == "" and not any(out_dir.iterdir()), command  # nothing ran, nothing written


def test_reproduce_with_a_file_of_a_named_presets_gains_gives_its_numbers_byte_for_byte(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    same, other = tmp_path / "same.json", tmp_path / "other.json"
    write_preset(same, load_tunings("paper-sim1"), name="copy of paper-sim1")
    write_preset(other, load_tunings("paper-sim1") | {"astrl": replace(preset("paper-sim1", "astrl"), alpha=0.9)},
                 name="alpha 0.9")
    texts = {}
    for name in ("paper-sim1", str(same), str(other)):
        js = tmp_path / f"{len(texts)}.json"
        code, _, err = call_main(main, ["reproduce", "sim1", "--law", "csmc,astrl", "--duration", "6", "--preset",
                                        name, "--json", js], capsys)
        assert code == 0, err
        texts[name] = js.read_text()
    named = json.loads(texts["paper-sim1"])
    assert json.loads(texts[str(same)])["preset"] == str(same)  # the path as given
    assert texts[str(same)] == texts["paper-sim1"].replace('"preset": "paper-sim1"',
                                                           f'"preset": {json.dumps(str(same))}')
    changed = json.loads(texts[str(other)])
    assert changed["laws"]["csmc"] == named["laws"]["csmc"]  # the file's other laws: the same gains
    assert changed["laws"]["astrl"]["peak_deg"] != named["laws"]["astrl"]["peak_deg"]


def _ctl(link: GroundLink, since: int = 0) -> np.ndarray:
    return np.array([list(r.msg.data[:38]) for r in link.received("DEBUG_FLOAT_ARRAY", since)])


def test_the_vehicle_flies_the_files_gains_and_a_law_switch_takes_the_files_gains(tuned_file: Path) -> None:
    links = {"file": GroundLink(VehicleConfig(preset=str(tuned_file))), "default": GroundLink()}
    for link in links.values():
        link.fly_to_hover()
        link.step_s(1.0)
    # what a ground station reads: the file's gains are the vehicle's parameters
    got = {name: [r.msg.param_value for r in link.send(mav.MAVLink_param_request_read_message(1, 1, b"STA_K1_Z", -1))
                  if r.name == "PARAM_VALUE"] for name, link in links.items()}
    assert got["file"] == [pytest.approx(3.5)] and got["default"] == [pytest.approx(3.0)]
    # what the autopilot flew: ASTRL's L(σ) never below the file's alpha (0.95); with default's 0.5 it dips
    low = {name: float(_ctl(link)[:, CTL_L].min()) for name, link in links.items()}
    assert low["file"] >= 0.95 - 1e-6 and low["default"] < 0.9, low
    ap = links["file"].vehicle.autopilot
    np.testing.assert_array_equal(ap.loop.p, ASTRL_TUNED.vector())
    # CTL_LAW: each law the file holds flies its gains; a law it does not hold flies default's
    for law, want in (("tsta", TSTA_TUNED), ("csmc", preset("default", "csmc")), ("astrl", ASTRL_TUNED)):
        assert links["file"].set_param("CTL_LAW", LAW_NAMES.index(law)) == LAW_NAMES.index(law)
        links["file"].step(5)
        assert ap.law == law
        np.testing.assert_array_equal(ap.loop.p, want.vector(), err_msg=law)
    assert _ctl(links["file"])[-1, 37] == LAW_NAMES.index("astrl")


def test_another_airframe_rescales_a_files_gains(tuned_file: Path) -> None:
    iris = AIRFRAMES["iris"]
    got = tunings_for(str(tuned_file), iris)
    assert got["astrl"] == scale_to_airframe(ASTRL_TUNED, iris)
    assert got["pid"] == scale_to_airframe(preset("default", "pid"), iris)
    assert tunings_for(str(tuned_file)) == _tuned()


def test_a_campaign_or_tune_report_given_as_a_preset_is_named_as_such(tmp_path: Path,
                                                                      capsys: pytest.CaptureFixture[str]) -> None:
    from sim_vehicle.campaign import CampaignSpec, build_report, run_campaign
    from sim_vehicle.paper.reproduce import to_json_text
    from sim_vehicle.tune import TuneConfig, run_tune, write_outputs

    spec = CampaignSpec("exp1", ("astrl", "csmc"), (0, 2), duration_s=6.0)
    campaign = tmp_path / "campaign-report.json"
    campaign.write_text(to_json_text(build_report(run_campaign(spec).rows, spec)))
    tune_dir = tmp_path / "tune"
    tune_dir.mkdir()
    write_outputs(run_tune(TuneConfig(law="astrl", trials=1, train_seeds=(0, 1), test_seeds=(1, 2),
                                      duration_s=6.0)), tune_dir)
    for path, command in ((campaign, "campaign"), (tune_dir / "report.json", "tune")):
        with pytest.raises(PresetError, match="^[^\n]+$") as exc:
            load_tunings(str(path))
        assert f"this is a sim-vehicle {command} report.json, not a preset" in str(exc.value)
        code, out, err = call_main(main, ["reproduce", "exp1", "--preset", str(path)], capsys)
        assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and "not a preset" in err, err
    assert load_tunings(str(tune_dir / "preset.json"))["astrl"] is not None  # the file beside it is one


def test_the_shipped_iris_preset_loads_for_every_law() -> None:
    """presets/iris-tuned.json (README "The Iris"): a complete preset as `sim-vehicle tune --airframe iris` wrote
    it, every law's gains readable, and its tuning history names the Iris runs' laws in chain order."""
    from sim_vehicle.presets import load_preset

    path = Path(__file__).resolve().parents[2] / "presets" / "iris-tuned.json"
    for law in LAW_NAMES:
        assert load_preset(str(path), law).law == law
    doc = json.loads(path.read_text())
    assert [b["law"] for b in doc["tuned"]["before"]] + [doc["tuned"]["law"]] == ["csmc", "tsta", "astrl", "pid"]
    assert doc["tuned"]["trials"] == 200
