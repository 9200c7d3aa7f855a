"""``gcs analyse`` over many files (README "gcs analyse", many files): the rows and the per-law table in memory,
the options' checks, and the whole command on a two-worker LocalCluster and against an unreachable scheduler
(the two process tests)."""

from __future__ import annotations

import json
import math
import socket
from pathlib import Path

import numpy as np
import pytest

from gcs.analysis import cluster, fleet_cli
from gcs.analysis.cli import _expand
from gcs.analysis.fleet import (
    COLUMNS,
    analyse_task,
    law_table,
    left_out,
    render_left_out,
    render_table,
    summary_row,
    write_summary,
)
from gcs.cli import main as gcs_main
from link.profile import law_code
from tests.cli_main import call_main
from tests.gcs.analyse_logs import SynthFlight, constant, write_flight

#: (file name, law, position offset from the objective, m east): rms_3d_m is the offset.
GOOD = [("a_csmc.mcap", "csmc", 0.02), ("b_csmc.mcap", "csmc", 0.04), ("c_csmc.mcap", "csmc", 0.09),
        ("d_astrl.mcap", "astrl", 0.01), ("e_astrl.mcap", "astrl", 0.03)]


def _flight(path: Path, law: str, offset_m: float) -> Path:
    code = float(law_code(law))
    return write_flight(path, SynthFlight(pos=constant((offset_m, 0.0, 0.0)), duration_s=5.0, gust_s=(1.0, 4.0),
                                          ctl=lambda _t: [0.0] * 37 + [code]))


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Five good flights of two laws, a file that is not MCAP, an empty one, one cut in its first records."""
    d = tmp_path_factory.mktemp("fleet")
    for name, law, off in GOOD:
        _flight(d / name, law, off)
    (d / "f_text.mcap").write_text("not an MCAP file\n")
    (d / "g_empty.mcap").write_bytes(b"")
    (d / "h_cut.mcap").write_bytes((d / "a_csmc.mcap").read_bytes()[:300])
    (d / "notes.txt").write_text("not a recording: the directory stands for its *.mcap files only\n")
    return d


BAD = ["f_text.mcap", "g_empty.mcap", "h_cut.mcap"]


def _rows(d: Path) -> list[dict[str, object]]:
    out = []
    for p in sorted(d.glob("*.mcap")):
        res = analyse_task(str(p))
        out.append(summary_row(res.path, res.report, res.error))
    return out


def test_rows_and_table_without_dask(logs: Path) -> None:
    rows = _rows(logs)
    assert [Path(str(r["file"])).name for r in rows] == [n for n, _l, _o in GOOD] + BAD
    assert all(set(r) == {name for name, _t in COLUMNS} for r in rows)
    for r, (_name, law, off) in zip(rows, GOOD, strict=False):
        assert r["error"] is None and r["law"] == law and r["recovered"] is False
        assert r["rms_3d_m"] == pytest.approx(off, abs=1e-6)  # float32 on the wire
        assert r["window_t0_s"] == pytest.approx(1.0, abs=0.11) and r["window_t1_s"] == pytest.approx(4.0, abs=0.11)
        assert r["received"] > 0 and r["lost"] == 0 and r["loss_fraction"] == 0.0
    for r in rows[len(GOOD):]:
        assert isinstance(r["error"], str) and str(r["file"]) in r["error"]
        assert all(r[k] is None for k, _t in COLUMNS if k not in ("file", "error"))
    assert "not an MCAP file" in str(rows[len(GOOD)]["error"])

    table = law_table(rows)
    assert table is not None and list(table) == ["astrl", "csmc"]
    for law in table:
        x = np.array([off for _n, lw, off in GOOD if lw == law])
        t = table[law]
        assert t["n"] == x.size
        s = t["rms_3d_m"]
        assert s["mean"] == pytest.approx(x.mean(), abs=1e-6)
        assert s["median"] == pytest.approx(np.median(x), abs=1e-6)
        assert s["std"] == pytest.approx(x.std(ddof=1), abs=1e-6)
        lo, hi = s["ci95"]
        assert x.min() - 1e-6 <= lo < s["mean"] < hi <= x.max() + 1e-6
    assert law_table(rows) == table  # the bootstrap is seeded: the same table every time
    text = render_table(table)
    assert "astrl" in text.splitlines()[2] and " 3 " in text.splitlines()[3]


def test_table_needs_two_laws_and_ignores_errors_and_nan() -> None:
    def row(law: str | None, v: float, error: str | None = None) -> dict[str, object]:
        return {**dict.fromkeys(n for n, _t in COLUMNS), "file": "x", "law": law, "rms_3d_m": v, "error": error}

    assert law_table([row("csmc", 0.1), row("csmc", 0.2), row(None, 0.3)]) is None
    t = law_table([row("csmc", 0.1), row("pid", 0.5), row("pid", math.nan), row("pid", 9.0, error="bad")])
    assert t is not None
    assert t["pid"]["n"] == 1 and t["pid"]["rms_3d_m"]["std"] is None and t["pid"]["rms_3d_m"]["ci95"] is None
    same = law_table([row("csmc", 0.1), row("pid", 0.2), row("pid", 0.2)])
    assert same is not None and same["pid"]["rms_3d_m"]["ci95"] == [0.2, 0.2]


def test_summary_parquet_round_trip(logs: Path, tmp_path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = _rows(logs)
    out = tmp_path / "summary.parquet"
    write_summary(out, rows)
    table = pq.read_table(out)
    assert table.schema.names == [n for n, _t in COLUMNS]
    assert table.schema.field("rms_3d_m").type == pa.float64() and table.schema.field("lost").type == pa.int64()
    assert table.to_pylist() == rows
    assert [p.name for p in tmp_path.iterdir()] == ["summary.parquet"]  # no temporary file left behind


def test_globs_are_expanded(logs: Path, tmp_path: Path) -> None:
    files, err = _expand(logs / "*_csmc.mcap")
    assert err is None and [p.name for p in files] == ["a_csmc.mcap", "b_csmc.mcap", "c_csmc.mcap"]
    assert _expand(logs / "zz*.mcap") == ([], f"{logs / 'zz*.mcap'}: no file matches")
    assert _expand(logs / "*.txt") == ([logs / "notes.txt"], None)  # a file it names is taken, as the shell would
    (tmp_path / "empty").mkdir()
    assert _expand(tmp_path / "emp*") == ([], f"{tmp_path / 'emp*'}: matches no *.mcap file")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "z.mcap").write_bytes((logs / "a_csmc.mcap").read_bytes())
    (tmp_path / "sub" / "y.mcap").write_bytes(b"")
    files, err = _expand(tmp_path / "s*")  # a matched directory stands for its *.mcap files, sorted
    assert err is None and files == [tmp_path / "sub" / "y.mcap", tmp_path / "sub" / "z.mcap"]


def test_one_file_or_no_fleet_option_starts_no_cluster(logs: Path, capsys: pytest.CaptureFixture[str],
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """Without --summary/--workers/--scheduler the files are analysed here, as before (no Dask; this test may not
    open a socket either, tests/conftest.py's guard)."""
    def refuse(*_a: object, **_k: object) -> None:
        raise AssertionError("started Dask")

    monkeypatch.setattr(fleet_cli, "run_fleet", refuse)
    code, out, err = call_main(gcs_main, ["analyse", logs / "a_csmc.mcap"], capsys)
    assert code == 0 and out.startswith(f"== {logs / 'a_csmc.mcap'}") and err == ""
    code, out, err = call_main(gcs_main, ["analyse", logs / "[ad]_*.mcap"], capsys)
    assert code == 0 and out.count("\n== ") == 1 and "per law" not in out and err == ""


def test_bad_fleet_options_one_line_exit_2(logs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases = {
        "workers 0": (["--workers", "0"], "--workers"),
        "workers text": (["--workers", "two"], "--workers"),
        "summary dir missing": (["--summary", tmp_path / "no" / "s.parquet"], "--summary"),
        "summary is a dir": (["--summary", tmp_path], "--summary"),
        "workers and scheduler": (["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], "--scheduler"),
    }
    for name, (opts, needle) in cases.items():
        code, out, err = call_main(gcs_main, ["analyse", logs, *opts], capsys)
        assert code == 2 and out == "", (name, code)
        assert len(err.splitlines()) == 1 and needle in err, (name, err)
    assert not (tmp_path / "no").exists()


@pytest.mark.process
def test_directory_on_two_workers(logs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The whole command on a LocalCluster: a row per file, the bad ones as error rows with their own stderr
    line, exit 1, the per-law table printed and in the JSON, whose ``files`` are what the serial run gives."""
    import pyarrow.parquet as pq

    summary, fleet_json, serial_json = tmp_path / "s.parquet", tmp_path / "fleet.json", tmp_path / "serial.json"
    code, out, err = call_main(gcs_main, ["analyse", logs, "--summary", summary, "--workers", "2",
                                          "--json", fleet_json], capsys)
    assert code == 1, err
    errors = err.splitlines()
    assert len(errors) == len(BAD) and all(line.startswith("gcs analyse: error: ") for line in errors)
    assert [next(b for b in BAD if b in line) for line in errors] == BAD

    rows = pq.read_table(summary).to_pylist()
    assert [Path(r["file"]).name for r in rows] == [n for n, _l, _o in GOOD] + BAD
    assert rows == _rows(logs)  # the workers' rows are the in-process ones
    assert [r["error"] is not None for r in rows] == [False] * len(GOOD) + [True] * len(BAD)

    doc = json.loads(fleet_json.read_text())
    assert doc["laws"] == json.loads(json.dumps(law_table(rows)))
    assert set(doc["laws"]) == {"astrl", "csmc"} and doc["laws"]["csmc"]["n"] == 3
    assert "hover score rms_3d_m per law" in out and out.count("\n== ") == len(GOOD) - 1

    code, _out, _err = call_main(gcs_main, ["analyse", *(logs / n for n, _l, _o in GOOD), "--json", serial_json],
                                 capsys)
    assert code == 0
    serial = json.loads(serial_json.read_text())
    assert doc["files"] == serial["files"]
    # the law segments' comparison (issue 17 item 9) is the serial run's, beside the per-file table
    assert doc["comparison"] == serial["comparison"] and set(doc["comparison"]["laws"]) == {"astrl", "csmc"}
    assert doc["comparison"]["laws"]["csmc"]["files"] == 3 and "law comparison over the law segments" in out


@pytest.mark.process
def test_unreachable_scheduler_one_line_exit_2(logs: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1.0)
    code, out, err = call_main(gcs_main, ["analyse", logs / "a_csmc.mcap", "--scheduler",
                                          f"tcp://127.0.0.1:{port}"], capsys)
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1 and f"--scheduler tcp://127.0.0.1:{port}" in err


@pytest.mark.process
def test_scheduler_address(logs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--scheduler ADDR``: the tasks go to the cluster at that address (here one started on loopback for the
    test, one worker process), and the summary is what the in-process rows are."""
    import pyarrow.parquet as pq
    from distributed import LocalCluster

    files = [logs / "a_csmc.mcap", logs / "d_astrl.mcap", logs / "g_empty.mcap"]
    summary = tmp_path / "s.parquet"
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cl:
        code, out, err = call_main(gcs_main, ["analyse", *files, "--scheduler", cl.scheduler_address,
                                              "--summary", summary], capsys)
        assert code == 1 and len(err.splitlines()) == 1 and "g_empty.mcap" in err
        assert cl.scheduler is not None and len(cl.scheduler.task_prefixes["analyse_task"].states) > 0
    rows = pq.read_table(summary).to_pylist()
    expected = [summary_row(r.path, r.report, r.error) for r in map(analyse_task, map(str, files))]
    assert rows == expected and [r["law"] for r in rows] == ["csmc", "astrl", None]
    assert "hover score rms_3d_m per law" in out


# ------------------------------------------------------------- a file with no gust: window_source "whole-record"

def _takeoff_then_hover(path: Path, law: str, offset_m: float) -> Path:
    """8 s: on the ground (u = 0, 1 m below the objective) for the first second, then hovering offset_m east of
    it; the gust over [4, 7) s."""
    code = float(law_code(law))

    def pos(t: np.ndarray) -> np.ndarray:
        return np.stack([np.full_like(t, 1.0 + offset_m), np.ones_like(t), np.where(t < 1.0, 0.0, 1.0)], axis=1)

    return write_flight(path, SynthFlight(pos=pos, duration_s=8.0, gust_s=(4.0, 7.0),
                                          ctl=lambda _t: [0.0] * 37 + [code]))


@pytest.fixture(scope="module")
def trunc_logs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two good TSTA flights, one CSMC, and trunc.mcap: the first 40 % of a TSTA recording, cut before the gust
    (t about 3.5 s), so its only window is the whole record with the take-off in it."""
    d = tmp_path_factory.mktemp("trunc")
    _takeoff_then_hover(d / "a_tsta.mcap", "tsta", 0.02)
    _takeoff_then_hover(d / "b_tsta.mcap", "tsta", 0.04)
    _takeoff_then_hover(d / "c_csmc.mcap", "csmc", 0.05)
    data = _takeoff_then_hover(d / "full.mcap", "tsta", 0.03).read_bytes()
    (d / "trunc.mcap").write_bytes(data[:len(data) * 4 // 10])
    (d / "full.mcap").unlink()
    return d


def test_whole_record_window_is_flagged_and_left_out_of_the_table(trunc_logs: Path) -> None:
    rows = _rows(trunc_logs)
    by_name = {Path(str(r["file"])).name: r for r in rows}
    cut = by_name["trunc.mcap"]
    assert cut["error"] is None and cut["recovered"] is True and cut["law"] == "tsta"  # the row is kept
    assert cut["window_source"] == "whole-record" and cut["window_t0_s"] == 0.0
    assert cut["rms_3d_m"] > 0.3  # the take-off counted: what would have spoilt TSTA's mean
    assert [by_name[n]["window_source"] for n in ("a_tsta.mcap", "b_tsta.mcap", "c_csmc.mcap")] == ["gust"] * 3

    table = law_table(rows)
    assert table is not None and table["tsta"]["n"] == 2 and table["csmc"]["n"] == 1
    assert table["tsta"]["rms_3d_m"]["mean"] == pytest.approx(0.03, abs=1e-6)  # the two gust-scored files only
    out = left_out(rows)
    assert out == [{"file": cut["file"], "law": "tsta", "window_source": "whole-record"}]
    note = render_left_out(out)
    assert "left out: 1 file(s) (tsta 1)" in note and "no gust" in note and "--window" in note
    assert render_left_out([]) == ""


def test_given_window_counts_every_file(trunc_logs: Path) -> None:
    rows = []
    for p in sorted(trunc_logs.glob("*.mcap")):
        res = analyse_task(str(p), window=(1.5, 3.0))
        rows.append(summary_row(res.path, res.report, res.error))
    assert [r["window_source"] for r in rows] == ["given"] * 4 and left_out(rows) == []
    table = law_table(rows)
    assert table is not None and table["tsta"]["n"] == 3  # trunc.mcap counts, scored over the window given
    assert table["tsta"]["rms_3d_m"]["mean"] == pytest.approx(0.03, abs=1e-6)


def _in_process(paths: list[str], **kw: object) -> list[object]:
    """``cluster.run_tasks`` without Dask: the same task function, here, in order."""
    progress = kw.get("progress")
    out = []
    for k, p in enumerate(paths):
        out.append(analyse_task(p, objective=kw.get("objective"), window=kw.get("window")))  # type: ignore[arg-type]
        if callable(progress):
            progress(k + 1, len(paths))
    return out


def test_fleet_command_warns_names_the_file_and_says_what_was_left_out(
        trunc_logs: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import pyarrow.parquet as pq

    monkeypatch.setattr(fleet_cli, "run_tasks", _in_process)
    summary, doc_path = tmp_path / "s.parquet", tmp_path / "fleet.json"
    code, out, err = call_main(gcs_main, ["analyse", trunc_logs, "--summary", summary, "--json", doc_path], capsys)
    assert code == 0, err  # analysed: a flagged file is not an error
    warnings = err.splitlines()
    assert len(warnings) == 1 and warnings[0].startswith("gcs analyse: warning: ")
    assert str(trunc_logs / "trunc.mcap") in warnings[0] and "whole record" in warnings[0]
    assert "window 0.00:3.50 s, the whole record: no gust found" in out  # the file's own text report
    table_text = out[out.index("hover score rms_3d_m per law"):]
    assert "left out: 1 file(s) (tsta 1)" in table_text and " tsta        2 " in table_text
    rows = pq.read_table(summary).to_pylist()
    assert [r["window_source"] for r in rows] == ["gust", "gust", "gust", "whole-record"]
    doc = json.loads(doc_path.read_text())
    assert doc["laws"]["tsta"]["n"] == 2 and doc["laws_left_out"] == left_out(rows)
    assert doc["files"][3]["hover"]["window_source"] == "whole-record"

    code, out, err = call_main(gcs_main, ["analyse", trunc_logs, "--summary", summary, "--window", "1.5:3"], capsys)
    assert code == 0 and err == "" and "left out" not in out and " tsta        3 " in out
