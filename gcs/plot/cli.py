"""``gcs plot FILE.mcap TOPIC.FIELD ... [--png OUT.png] [--size WxH]``: recorded fields against time.

Without ``--png`` a terminal plot (plotext) goes to stdout, coloured when stdout is a terminal and ``NO_COLOR`` is
not set, followed by the mode changes and events with their times; with ``--png`` a matplotlib figure is written
there instead. Names are described in :mod:`gcs.plot.series`. A file that cannot be opened or is not MCAP, a name
that does not parse or names nothing in the file (the line lists what there is): one ``gcs plot: error: …`` line
on stderr and exit 2, nothing written. A truncated or damaged file is plotted from what could be read, and a
``gcs plot: recovered: …`` line on stderr says what that was.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path
from typing import Any

PROG = "gcs plot"


def parse_size(text: str) -> tuple[int, int]:
    """``"WxH"`` (characters) -> (W, H), each 20..1000. Raises argparse.ArgumentTypeError."""
    parts = text.lower().split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        w = h = 0
    if len(parts) != 2 or not (20 <= w <= 1000 and 10 <= h <= 1000):
        raise argparse.ArgumentTypeError(f"expected WxH characters (W 20..1000, H 10..1000), got {text!r}")
    return w, h


def register(sub: Any) -> None:
    """Add the ``plot`` subparser to ``gcs``'s subparsers (``func=run``)."""
    p = sub.add_parser("plot", help="plot recorded fields against time (terminal or PNG), modes and events marked",
                       description="Plot fields of an MCAP recording against time, with the vehicle's mode "
                                   "changes and the ground station's events marked.")
    p.add_argument("file", type=Path, metavar="FILE.mcap", help="an MCAP recording (finished or truncated)")
    p.add_argument("names", nargs="+", metavar="TOPIC.FIELD",
                   help="e.g. ATTITUDE.roll, SERVO_OUTPUT_RAW.servo1_raw, ATTITUDE_QUATERNION.repr_offset_q[2], "
                        "DEBUG_FLOAT_ARRAY[CTL].data[0], NAMED_VALUE_FLOAT[U1].value, /gcs/hover_score.rms_3d_m")
    p.add_argument("--png", type=Path, metavar="OUT.png", default=None, help="write a PNG instead of printing")
    p.add_argument("--size", type=parse_size, metavar="WxH", default=None,
                   help="terminal plot size in characters (default: the terminal's)")
    p.set_defaults(func=run, parser=p)


def _error(text: str) -> int:
    print(f"{PROG}: error: {text}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    from gcs.plot import render
    from gcs.plot.series import PlotError, load, parse_spec
    from gcs.recorder.reader import RecordingReadError

    path: Path = args.file
    if not path.is_file():
        return _error(f"{path}: {'not a regular file' if path.exists() else 'no such file'}")
    if args.png is not None and not args.png.parent.is_dir():
        return _error(f"--png: directory {args.png.parent} does not exist")
    try:
        specs = [parse_spec(n) for n in args.names]
        data = load(path, specs)
    except PlotError as exc:
        return _error(str(exc))
    except RecordingReadError as exc:
        return _error(str(exc))
    except OSError as exc:
        return _error(f"{path}: {exc.strerror or exc}")
    if data.recovered:
        print(f"{PROG}: recovered: {data.recovered}", file=sys.stderr)
    if args.png is not None:
        try:
            render.png(data, args.png, f"{path.name}: {', '.join(args.names)}")
        except OSError as exc:
            return _error(f"--png {args.png}: {exc.strerror or exc}")
        print(f"wrote {args.png}")
        return 0
    cols, rows = args.size or shutil.get_terminal_size((100, 30))
    colour = sys.stdout.isatty() and "NO_COLOR" not in os.environ
    print(render.terminal(data, cols, max(rows - 3, 10), colour))
    for line in render.listing(data):
        print(line)
    return 0
