"""``gcs analyse``'s signing report from ``/mavlink/raw``: how much was signed, the live verdicts, offline checks.

Recordings are written by our ``Recorder`` the way ``gcs.client.Vehicle`` writes them (a signing vehicle's frames
through a client codec with or without the key, refused frames raw only with their verdict), then read back by
``gcs analyse`` in-process. A recording made without a key must say that nothing was verified.
"""

from __future__ import annotations

import base64
import hashlib
import json
from pathlib import Path

import pytest

from gcs.analysis import analyse_file, load_flight
from gcs.analysis.signing import SigningCounter
from gcs.cli import main as gcs_main
from gcs.client.signing import SigningMonitor
from gcs.recorder import Recorder
from link.codec import Codec
from link.dialect import mav
from link.signing_session import SigningSession, key_id
from tests.cli_main import call_main

KEY = hashlib.sha256(b"analyse test").digest()
WRONG = hashlib.sha256(b"not it").digest()
T0_NS = 1_765_000_000_000_000_000
N = 200  # position samples at 50 Hz


def _record(path: Path, *, client_key: bytes | None, vehicle_key: bytes | None = KEY, spoof_every: int = 0,
            replay_at: int | None = None) -> Path:
    """A 4 s hover: LOCAL_POSITION_NED at 50 Hz from a vehicle signing with ``vehicle_key``, received by a client
    with ``client_key``; every ``spoof_every``-th sample an unsigned spoofed STATUSTEXT; at ``replay_at`` the
    previous frame again. The client sends a signed HEARTBEAT each second when it has a key."""
    vehicle = Codec(sysid=1, compid=1, signing=None if vehicle_key is None else SigningSession(
        vehicle_key, link_id=4, clock=lambda: t_ns / 1e9))
    spoofer = Codec(sysid=1, compid=1)
    mon = SigningMonitor(client_key, 9, clock=lambda: t_ns / 1e9)
    client = Codec(sysid=255, compid=190, signing=mon.session)
    t_ns = T0_NS
    last = b""
    with Recorder(path) as rec:
        for k in range(N):
            t_ns = T0_NS + k * 20_000_000
            raws = [vehicle.encode(mav.MAVLink_local_position_ned_message(5000 + 20 * k, 1.0, 1.0, -1.0, 0, 0, 0))]
            if k % 50 == 0:
                raws.append(vehicle.encode(mav.MAVLink_heartbeat_message(2, 12, 0x81, 0, 4, 3)))
                hb = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
                rec.record_tx(hb, client.encode(hb), t_ns)
            if spoof_every and k % spoof_every == spoof_every - 1:
                raws.append(spoofer.encode(mav.MAVLink_statustext_message(4, b"spoofed")))
            if replay_at == k:
                raws.append(last)
            for raw in raws:
                for f in client.decode_datagram(raw):
                    rec.record_rx(f, t_ns, verdict=mon.verdict(f))
                for f, v in client.rejected_frames:
                    rec.record_raw("rx", f.raw, t_ns, verdict=mon.refused(f, v), refused=True)
            last = raws[0]
    return path


def test_a_signed_verified_recording_reports_every_frame_and_the_refused_ones(tmp_path: Path) -> None:
    path = _record(tmp_path / "live.mcap", client_key=KEY, spoof_every=40, replay_at=100)
    sg = analyse_file(path).signing
    assert sg is not None
    d = sg.to_dict()
    spoofs = N // 40
    assert d["rx"]["frames"] == N + 4 + spoofs + 1
    assert d["rx"]["unsigned"] == spoofs and d["rx"]["link_ids"] == [4]
    assert d["tx"] == {"frames": 4, "signed": 4, "unsigned": 0, "signed_fraction": 1.0, "link_ids": [9]}
    assert d["verified_live"] is True and d["any_failed"] is True and d["offline"] is None
    assert d["live"]["verdicts"]["ok"] == N + 4
    assert d["live"]["verdicts"]["unsigned"] == spoofs and d["live"]["verdicts"]["replay"] == 1
    assert d["live"]["failed"] == spoofs + 1
    # offline with the same key, in file order with the log times as the clock: the same verdicts as live
    again = analyse_file(path, signing_key=KEY).signing
    assert again is not None and again.offline is not None
    assert again.offline["verdicts"] == d["live"]["verdicts"] and again.offline["key_id"] == key_id(KEY)
    # a refused frame is not the vehicle's: the replayed position sample is not a second sample
    assert load_flight(path).pos_t_s.size == N


def test_a_recording_without_a_key_says_it_was_not_verified(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    path = _record(tmp_path / "nokey.mcap", client_key=None)
    d = analyse_file(path).signing.to_dict()  # type: ignore[union-attr]
    assert d["verified_live"] is False and d["live"] is None and d["any_failed"] is None
    assert d["rx"]["signed_fraction"] == 1.0 and d["tx"]["frames"] == 4 and d["tx"]["signed"] == 0
    code, out, err = call_main(gcs_main, ["analyse", str(path)], capsys)
    assert code == 0, err
    assert "not verified live: recorded without a key" in out and "verified offline" not in out
    assert "FAILED" not in out and "none failed" not in out  # it claims nothing either way
    # checked offline now: with the right key every frame verifies, with another none does
    key_file = tmp_path / "k"
    key_file.write_text(KEY.hex())
    key_file.chmod(0o600)
    code, out, err = call_main(gcs_main, ["analyse", str(path), "--signing-key", str(key_file), "--json", "-"],
                               capsys)
    assert code == 0, err
    off = json.loads(out)["files"][0]["signing"]
    assert off["offline"]["verdicts"]["ok"] == N + 4 and off["offline"]["failed"] == 0 and off["any_failed"] is False
    wrong = analyse_file(path, signing_key=WRONG).signing
    assert wrong is not None and wrong.offline is not None
    assert wrong.offline["verdicts"]["bad_signature"] == N + 4 and wrong.any_failed is True


def test_an_unsigned_vehicle_with_a_keyed_client_is_all_refused_and_says_so(tmp_path: Path) -> None:
    path = _record(tmp_path / "unsigned-vehicle.mcap", client_key=KEY, vehicle_key=None)
    with pytest.raises(Exception, match="no position data"):  # every sample was refused: nothing to score
        analyse_file(path)
    counter = SigningCounter()
    from gcs.recorder.reader import read_filtered

    read_filtered(path, topics=(), sinks={"/mavlink/raw": counter.add})
    r = counter.report()
    assert r.rx["signed"] == 0 and r.live is not None and r.live["verdicts"]["unsigned"] == N + 4 and r.any_failed


def test_old_raw_records_without_signing_fields_are_read_from_their_bytes() -> None:
    signed = Codec(sysid=1, compid=1, signing=SigningSession(KEY, clock=lambda: T0_NS / 1e9, link_id=42)).encode(
        mav.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3))
    plain = Codec(sysid=1, compid=1).encode(mav.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3))
    c = SigningCounter()
    for raw in (signed, plain):
        c.add(T0_NS, json.dumps({"dir": "rx", "b64": base64.b64encode(raw).decode(), "len": len(raw),
                                 "msg_id": 0, "_sysid": 1, "_compid": 1, "_seq": 0}).encode())
    c.add(T0_NS, b"not json")
    r = c.report()
    assert r.rx["frames"] == 2 and r.rx["signed"] == 1 and r.rx["link_ids"] == [42] and r.skipped == 1
    assert r.live is None and not r.verified


@pytest.mark.parametrize("extra", [["--signing-key", "{missing}"], ["--signing-key", "{loose}"],
                                   ["--signing-key", "{good}", "--workers", "1"],
                                   ["--signing-passphrase", "x", "--summary", "{tmp}/s.parquet"]])
def test_bad_signing_options_are_one_line_and_exit_2(extra: list[str], tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    loose, good = tmp_path / "loose", tmp_path / "good"
    for p in (loose, good):
        p.write_text(KEY.hex())
    loose.chmod(0o644)
    good.chmod(0o600)
    argv = [a.format(missing=tmp_path / "nope", loose=loose, good=good, tmp=tmp_path) for a in extra]
    code, out, err = call_main(gcs_main, ["analyse", str(tmp_path / "x.mcap"), *argv], capsys)
    assert code == 2 and out == "" and len(err.splitlines()) == 1 and err.startswith("gcs analyse: error: "), err
