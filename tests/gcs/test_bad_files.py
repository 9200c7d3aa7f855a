"""Bad files to ``gcs analyse`` and ``gcs convert`` (issue 11, part 4): a corpus (tests/gcs/bad_files.py)
where each case states what it gets; never a traceback, never a hang.

The corpus runs in-process through ``gcs.cli.main`` (fast, and an uncaught exception fails the test); the
cases that involve the console script itself (exit status, a closed pipe, a FIFO, several inputs) run the
real ``gcs`` script with a bounded wait.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.cli import main
from tests.gcs.bad_files import MAGIC, Case, content_cases, first_position_chunk_end, good_flight, truncation_offsets
from tests.gcs.bad_files import truncated as truncated_case

GCS = Path(sys.executable).parent / "gcs"
CASES = content_cases()


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return good_flight(tmp_path_factory.mktemp("good") / "good.mcap")


def _analyse(capsys: pytest.CaptureFixture[str], *args: str | Path) -> tuple[int, str, str]:
    code = main(["analyse", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def _check(expect: str, code: int, out: str, err: str) -> None:
    assert "Traceback" not in err + out
    errors = [ln for ln in err.splitlines() if ln.startswith("gcs analyse: error: ")]
    if expect == "error":
        assert code == 2 and len(errors) == 1 and err.strip() == errors[0], err
        assert out == ""
    else:
        assert code == 0 and not errors, err
        assert "hover score" in out
        recovered = [ln for ln in out.splitlines() if ln.startswith("recovered")]  # (a path may say it too)
        assert bool(recovered) == (expect == "recovered"), out


@pytest.mark.timeout(120)
@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_analyse_bad_content(case: Case, good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = case.build(good, tmp_path)
    _check(case.expect, *_analyse(capsys, path))


def test_recovered_line_says_what_was_skipped(good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    case = next(c for c in CASES if c.name == "missing-sysid")
    code, out, _err = _analyse(capsys, case.build(good, tmp_path))
    line = next(ln for ln in out.splitlines() if ln.startswith("recovered"))
    assert code == 0 and "skipped 1 message" in line and "/mavlink/LOCAL_POSITION_NED 1" in line


@pytest.mark.timeout(300)
def test_analyse_truncated_at_many_offsets(good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Cut before the end of the first chunk holding a position sample: error; after it: recovered."""
    data = good.read_bytes()
    boundary = first_position_chunk_end(data)
    offsets = truncation_offsets(data)
    assert len(offsets) > 60 and any(o < boundary for o in offsets) and any(o >= boundary for o in offsets)
    for off in offsets:
        path = truncated_case(off)(good, tmp_path)
        code, out, err = _analyse(capsys, path)
        try:
            _check("error" if off < boundary else "recovered", code, out, err)
        except AssertionError as exc:
            raise AssertionError(f"cut at {off} of {len(data)} (boundary {boundary}): {exc}") from exc
        path.unlink()


def test_directory_inputs(good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    empty_dir = tmp_path / "nothing"
    empty_dir.mkdir()
    (empty_dir / "notes.txt").write_text("no recordings here")
    code, out, err = _analyse(capsys, empty_dir)
    assert code == 2 and err.count("gcs analyse: error: ") == 1 and "without *.mcap" in err and out == ""

    mixed = tmp_path / "mixed"
    mixed.mkdir()
    (mixed / "a.mcap").write_bytes(good.read_bytes())
    (mixed / "b.mcap").write_bytes(b"")
    (mixed / "c.mcap").write_bytes(good.read_bytes())
    code, out, err = _analyse(capsys, mixed)
    assert code == 1 and err.count("gcs analyse: error: ") == 1 and "b.mcap" in err
    assert out.count("hover score") == 2 and "a.mcap" in out and "c.mcap" in out


def test_several_inputs_each_bad_one_gets_its_line(good: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    code, out, err = _analyse(capsys, tmp_path / "missing.mcap", good, empty, good)
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 2 and all(ln.startswith("gcs analyse: error: ") for ln in lines)
    assert "missing.mcap: no such file or directory" in lines[0] and "empty.mcap" in lines[1]
    assert out.count("hover score") == 2
    code, out, err = _analyse(capsys, tmp_path / "missing.mcap", empty)
    assert code == 2 and len(err.strip().splitlines()) == 2 and out == ""


def test_json_stdout_stays_json_with_recovered_note_on_stderr(good: Path, tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    import json

    case = next(c for c in CASES if c.name == "json-null")
    code, out, err = _analyse(capsys, case.build(good, tmp_path), "--json", "-")
    doc = json.loads(out)
    assert code == 0 and doc["files"][0]["skipped_messages"] == {"/mavlink/LOCAL_POSITION_NED": 1}
    assert "recovered" in err and "warning" in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads a file whatever its mode")
def test_unreadable_file(good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "locked.mcap"
    p.write_bytes(good.read_bytes())
    p.chmod(0)
    code, _out, err = _analyse(capsys, p)
    assert code == 2 and err.count("gcs analyse: error: ") == 1 and "ermission denied" in err


# ------------------------------------------------------------------ the real console script

def _run(*args: str | Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(GCS), *map(str, args)], capture_output=True, text=True, timeout=timeout)


def test_script_fifo_and_random_file(tmp_path: Path) -> None:
    """A FIFO is not opened (it would block); random bytes: one line, exit 2."""
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    rnd = tmp_path / "random.mcap"
    rnd.write_bytes(os.urandom(10_000))
    r = _run("analyse", fifo, rnd)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 2, r.stderr
    assert "not a regular file" in lines[0] and "not an MCAP file" in lines[1] and "Traceback" not in r.stderr


def test_script_closed_pipe_ends_quietly(tmp_path: Path) -> None:
    """``gcs analyse F | head -1`` with a report far larger than a pipe buffer."""
    path = good_flight(tmp_path / "f.mcap")
    events = tmp_path / "events.mcap"  # the flight and 4000 events: a report of ~300 kB
    _many_events(path, events, 4000)
    proc = subprocess.Popen([str(GCS), "analyse", str(events)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    first = proc.stdout.readline()
    proc.stdout.close()  # what `head -1` does
    try:
        err = proc.stderr.read().decode()
        code = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert first.startswith(b"== ") and code == 0 and err == "", err


def _many_events(src: Path, dst: Path, n: int) -> None:
    from mcap.writer import Writer

    from tests.gcs.bad_files import copy_messages

    with open(dst, "wb") as out:
        w = Writer(out)
        w.start()
        t0 = copy_messages(src, w)
        sid = w.register_schema("gcs.Event", "jsonschema", b'{"type": "object"}')
        cid = w.register_channel("/gcs/events", "json", sid)
        for k in range(n):
            w.add_message(cid, t0 + k * 1000, f'{{"kind": "note", "data": {{"k": {k}, "pad": "{"x" * 20}"}}}}'.encode(),
                          t0 + k * 1000)
        w.finish()


# ------------------------------------------------------------------ gcs convert

CONVERT_CASES = [c for c in CASES if c.name in {
    "empty", "random-bytes", "magic-only", "magic-then-random", "text-file", "second-chunk-bad-opcode",
    "second-chunk-bad-opcode-no-footer", "second-chunk-length-2^62", "second-chunk-length-2^62-no-footer",
    "footer-summary-offset-damaged", "protobuf-mcap", "ros1-mcap",
    "json-mcap-of-another-program", "unchunked-mcap-of-ours"}]


def _convert(capsys: pytest.CaptureFixture[str], src: Path, dst: Path) -> tuple[int, str, str]:
    code = main(["convert", str(src), str(dst), "--force"])
    out, err = capsys.readouterr()
    return code, out, err


def _check_convert(code: int, out: str, err: str) -> str:
    """What convert did: "error" (exit 2, one error line), "warning" (exit 0, a warning line) or "ok"."""
    assert "Traceback" not in err + out
    errors = [ln for ln in err.splitlines() if ln.startswith("gcs convert: error: ")]
    if code == 2:
        assert len(errors) == 1 and err.strip() == errors[0], err
        return "error"
    assert code == 0 and not errors, err
    return "warning" if any("warning" in ln for ln in err.splitlines()) else "ok"


CONVERT_EXPECT = {"empty": "error", "random-bytes": "error", "magic-only": "error", "magic-then-random": "error",
                  "text-file": "error", "second-chunk-bad-opcode": "ok", "second-chunk-length-2^62": "ok",
                  # the recorder's first chunk holds the first frame whole (its position message and its raw
                  # bytes: one record call is one chunk's), so the raw channel is defined there: the frames
                  # before the damage are converted, with a warning (the rest of chunk 2 skipped, or the end)
                  "second-chunk-bad-opcode-no-footer": "warning", "second-chunk-length-2^62-no-footer": "warning",
                  "footer-summary-offset-damaged": "ok", "protobuf-mcap": "error", "ros1-mcap": "error",
                  "json-mcap-of-another-program": "error", "unchunked-mcap-of-ours": "ok"}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("case", CONVERT_CASES, ids=[c.name for c in CONVERT_CASES])
def test_convert_bad_mcap(case: Case, good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = case.build(good, tmp_path)
    assert _check_convert(*_convert(capsys, src, tmp_path / "out.tlog")) == CONVERT_EXPECT[case.name]


@pytest.mark.timeout(120)
@pytest.mark.parametrize("payload", [b"null", b"\xff\xfe", b'{"dir": "rx"}', b'{"dir": "up", "b64": "AAAA"}',
                                     b'{"dir": "rx", "b64": "***"}', b"[1]"])
def test_convert_skips_an_undecodable_raw_frame(payload: bytes, good: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """One bad /mavlink/raw message: the other frames are converted, a warning says one was skipped."""
    from tests.gcs.bad_files import injected

    src = injected("raw.mcap", "/mavlink/raw", payload)(good, tmp_path)
    code, out, err = _convert(capsys, src, tmp_path / "out.tlog")
    assert _check_convert(code, out, err) == "warning" and "skipped 1" in err
    good_code, good_out, _ = _convert(capsys, good, tmp_path / "ref.tlog")
    n_good = int(good_out.split(": ")[1].split(" frames")[0])
    assert good_code == 0 and f": {n_good - 1} frames" in out


@pytest.mark.timeout(300)
def test_convert_truncated_at_many_offsets(good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Cut before the end of the first chunk with a raw frame: nothing to convert (error); after it: the
    readable part (warning)."""
    data = good.read_bytes()
    boundary = first_position_chunk_end(data, "/mavlink/raw")
    for off in truncation_offsets(data, count=20):
        src = truncated_case(off)(good, tmp_path)
        got = _check_convert(*_convert(capsys, src, tmp_path / "out.tlog"))
        assert got == ("error" if off < boundary else "warning"), f"cut at {off} (boundary {boundary})"
        src.unlink()


def test_convert_bad_tlogs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for name, data, expect in [("empty.tlog", b"", "error"), ("random.tlog", os.urandom(5000), "error"),
                               ("magic.tlog", MAGIC * 10, "error")]:
        src = tmp_path / name
        src.write_bytes(data)
        assert _check_convert(*_convert(capsys, src, tmp_path / "out.mcap")) == expect, name
