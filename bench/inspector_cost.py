"""What the MAVLink inspector costs the client's receive path, against the decoding it follows, same run.

Data: ``-n`` (50,000) frames of our vehicle's stream mix (ATTITUDE, LOCAL_POSITION_NED, DEBUG_FLOAT_ARRAY CTL,
ATTITUDE_QUATERNION, WIND_COV, SERVO_OUTPUT_RAW, HEARTBEAT), encoded once, one per datagram. The baseline decodes
them with ``link.codec.Codec.decode_datagram``; the measured path decodes them and feeds each frame to
``gcs.client.inspector.MessageInspector.on_frame`` (what ``Vehicle``'s receive loop does), first with nothing
plotted, then with 8 fields plotted. Prints µs per frame of each (best of ``-r`` repeats) and the ratios.

Usage: python bench/inspector_cost.py [-n N] [-r REPEATS]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from gcs.client.inspector import FieldKey, MessageInspector, MessageKey  # noqa: E402
from link.codec import Codec  # noqa: E402
from link.dialect import mav  # noqa: E402


def _stream(n: int) -> list[bytes]:
    v = Codec(sysid=1, compid=1)
    mix = [mav.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0, 0, 0),
           mav.MAVLink_local_position_ned_message(1, 1.0, 2.0, -3.0, 0, 0, 0),
           mav.MAVLink_debug_float_array_message(1, b"CTL", 1, [float(i) for i in range(58)]),
           mav.MAVLink_attitude_quaternion_message(1, 1, 0, 0, 0, 0, 0, 0, [0, 0, 0, 0]),
           mav.MAVLink_wind_cov_message(1, 1, 2, 0, 0, 0, 1, 0, 0),
           mav.MAVLink_servo_output_raw_message(1, 0, *([1500] * 8)),
           mav.MAVLink_heartbeat_message(2, 12, 0x81, 4 << 16 | 3 << 24, 4, 3)]
    return [v.encode(mix[k % len(mix)]) for k in range(n)]


def _run(grams: list[bytes], inspector: MessageInspector | None) -> float:
    c = Codec(sysid=255, compid=190)
    t0 = time.perf_counter()
    for k, g in enumerate(grams):
        for frame in c.decode_datagram(g):
            if inspector is not None:
                inspector.on_frame(frame, k * 1e-3)
    return (time.perf_counter() - t0) / len(grams) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=50_000)
    ap.add_argument("-r", "--repeats", type=int, default=5)
    a = ap.parse_args()
    grams = _stream(a.n)
    picked = [FieldKey(MessageKey(1, 1, "ATTITUDE"), f) for f in ("roll", "pitch", "yaw")] + [
        FieldKey(MessageKey(1, 1, "DEBUG_FLOAT_ARRAY"), f"data[{i}]") for i in range(5)]
    base, bare, plotted = [], [], []
    for _ in range(a.repeats):
        base.append(_run(grams, None))
        bare.append(_run(grams, MessageInspector()))
        insp = MessageInspector()
        for key in picked:
            insp.watch(key)
        plotted.append(_run(grams, insp))
    b, i0, i8 = min(base), min(bare), min(plotted)
    print(f"decode only:               {b:6.2f} us/frame")
    print(f"decode + inspector:        {i0:6.2f} us/frame  ratio {i0 / b:.2f}")
    print(f"decode + inspector, 8 fields plotted: {i8:6.2f} us/frame  ratio {i8 / b:.2f}")


if __name__ == "__main__":
    main()
