"""Frames of message ids our dialect does not know (PX4 streams messages of its own dialect between the
common ones, about 1.5 % of its frames) take sequence numbers too: the recording keeps their bytes
(``/mavlink/raw``) and headers (``/mavlink/UNKNOWN_ID``), and the link figures do not count them as lost.
Before, `gcs experiment --connect` against PX4 SITL reported 3 % loss ("LOSSY") on a loopback link."""

from __future__ import annotations

from pathlib import Path

from gcs.analysis.link import link_report
from gcs.analysis.load import load_flight
from gcs.recorder.writer import Recorder
from link.codec import Codec
from link.dialect import mav


def _position(t_ms: int) -> mav.MAVLink_local_position_ned_message:
    return mav.MAVLink_local_position_ned_message(t_ms, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0)


def _write(path: Path, *, with_unknown: bool) -> None:
    tx, rx = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    with Recorder(path) as rec:
        for k in range(200):
            raw = tx.encode(_position(20 * k))
            t_ns = 1_700_000_000_000_000_000 + k * 20_000_000
            for frame in rx.decode_datagram(raw):
                rec.record_rx(frame, t_ns)
            if k % 10 == 5:  # an id of another dialect, with the sender's next sequence number
                unknown = bytearray(tx.encode(mav.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3)))
                unknown[7:10] = (60000).to_bytes(3, "little")
                assert rx.decode_datagram(bytes(unknown)) == [] and len(rx.unknown_frames) == 1
                if with_unknown:
                    rec.record_raw("rx", rx.unknown_frames[0].raw, t_ns + 1000)


def test_unknown_ids_are_not_lost_frames(tmp_path: Path) -> None:
    _write(tmp_path / "with.mcap", with_unknown=True)
    _write(tmp_path / "without.mcap", with_unknown=False)
    src = {(s["sysid"], s["compid"]): s for s in link_report(load_flight(tmp_path / "with.mcap")).sources}
    assert src[(1, 1)]["received"] == 220 and src[(1, 1)]["lost"] == 0
    # the same stream recorded without them: their 20 sequence numbers look lost
    src = {(s["sysid"], s["compid"]): s for s in link_report(load_flight(tmp_path / "without.mcap")).sources}
    assert src[(1, 1)]["received"] == 200 and src[(1, 1)]["lost"] == 20
