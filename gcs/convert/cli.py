"""``gcs convert IN OUT``: tlog (MAVProxy / QGroundControl / Mission Planner telemetry log) <-> MCAP in our
layout (``gcs.recorder``), and PX4 ULog -> MCAP (:mod:`gcs.convert.ulog`).

The direction comes from the extensions (``.tlog``, ``.mcap``, ``.ulg``), or from ``--from`` / ``--to``. A
frame of the tlog whose source system is ``--gcs-sysid`` (default 255) is taken as sent by the ground
station. Bad input prints one ``gcs convert: error: ...`` line on stderr and exits with 2; a damaged tlog, a
truncated MCAP or a truncated or damaged ULog converts what is readable and says on stderr how much was not.
Modules: :mod:`gcs.convert.tlog` (tlog records, resync), :mod:`gcs.convert.mcap_raw` (``/mavlink/raw`` of
finished and truncated files), :mod:`gcs.convert.core` (the two tlog conversions), :mod:`gcs.convert.ulog` and
:mod:`gcs.convert.ulog_read` (ULog).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from gcs.convert import DEFAULT_GCS_SYSID

FORMATS = ("tlog", "mcap", "ulg")


def register(sub: Any) -> None:
    """Add the ``convert`` subparser to the argparse subparsers ``sub`` (``func=run``)."""
    p = sub.add_parser("convert", help="tlog <-> MCAP, PX4 ULog -> MCAP",
                       description="Convert a tlog or a PX4 ULog to an MCAP recording in our layout, or an MCAP "
                                   "to a tlog.")
    p.add_argument("input", metavar="IN", type=Path, help="IN.tlog, IN.ulg or IN.mcap")
    p.add_argument("output", metavar="OUT", type=Path, help="OUT.mcap or OUT.tlog")
    p.add_argument("--from", dest="src_format", choices=FORMATS, default=None,
                   help="format of IN (default: from its extension)")
    p.add_argument("--to", dest="dst_format", choices=FORMATS, default=None,
                   help="format of OUT (default: from its extension)")
    p.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    p.add_argument("--gcs-sysid", type=_sysid, default=DEFAULT_GCS_SYSID, metavar="N",
                   help="tlog -> MCAP: frames from this source system are the ground station's (sent, "
                        "/gcs/tx/...); default 255 (MAVProxy, QGroundControl, Mission Planner, gcs)")
    p.set_defaults(func=run, parser=p)


def _sysid(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 1 <= v <= 255:
        raise argparse.ArgumentTypeError(f"must be 1..255, got {v}")
    return v


class _Refused(Exception):
    """A check before converting failed; the message is the one line to print."""


def _format(path: Path, given: str | None, which: str) -> str:
    if given is not None:
        return given
    ext = path.suffix.lower().lstrip(".")
    if ext not in FORMATS:
        opt = "--from" if which == "IN" else "--to"
        ext_txt = repr(path.suffix) if path.suffix else "(none)"
        raise _Refused(f"{which} {path}: cannot tell the format from the extension {ext_txt} "
                       f"(expected .tlog, .ulg or .mcap, or give {opt})")
    return ext


def _check_paths(args: argparse.Namespace) -> tuple[str, str]:
    src, dst = args.input, args.output
    fmt_in, fmt_out = _format(src, args.src_format, "IN"), _format(dst, args.dst_format, "OUT")
    if fmt_out == "ulg":
        raise _Refused(f"OUT {dst}: cannot write a ULog (a .ulg converts to .mcap only)")
    if fmt_in == "ulg" and fmt_out != "mcap":
        raise _Refused(f"a ULog converts to mcap only, not to {fmt_out}")
    if fmt_in == fmt_out:
        raise _Refused(f"IN and OUT are both {fmt_in}: converting needs one tlog and one mcap")
    if not src.exists():
        raise _Refused(f"IN {src}: no such file")
    if not src.is_file():
        raise _Refused(f"IN {src}: not a regular file")
    parent = dst.parent
    if not parent.is_dir():
        raise _Refused(f"OUT {dst}: directory {parent} does not exist")
    if dst.is_dir():
        raise _Refused(f"OUT {dst}: is a directory")
    if dst.exists():
        if dst.resolve() == src.resolve():
            raise _Refused(f"OUT {dst} is IN")
        if not args.force:
            raise _Refused(f"OUT {dst} exists (use --force to overwrite)")
    return fmt_in, fmt_out


def _span_s(first_ns: int, last_ns: int) -> float:
    return (last_ns - first_ns) / 1e9


def _report_tlog(args: argparse.Namespace, r: Any) -> None:
    st = r.stats
    print(f"{args.input} -> {args.output}: {r.frames} frames ({r.rx} received, {r.tx} sent by sysid "
          f"{args.gcs_sysid}; {r.unknown} with unknown message ids kept on /mavlink/raw only), "
          f"{_span_s(r.first_us * 1000, r.last_us * 1000):.3f} s of log time")
    if st.bytes_skipped:
        print(f"gcs convert: warning: {args.input}: skipped {st.bytes_skipped} of {st.bytes_total} bytes in "
              f"{st.skipped_runs} damaged stretch(es), the first at byte {st.first_skip_offset}; resynced "
              f"on the next valid frame", file=sys.stderr)


def _report_mcap(args: argparse.Namespace, r: Any) -> None:
    print(f"{args.input} -> {args.output}: {r.frames} frames ({r.rx} received, {r.tx} sent), "
          f"{_span_s(r.first_ns, r.last_ns):.3f} s of log time, {r.bytes_written} bytes")
    if not r.complete:
        print(f"gcs convert: warning: {args.input} is truncated or damaged ({r.problem}): converted the "
              f"{r.frames} frames read before byte ~{r.bytes_read} of {r.bytes_total}", file=sys.stderr)
    if r.skipped:
        print(f"gcs convert: warning: {args.input}: skipped {r.skipped} /mavlink/raw message(s) that are not raw "
              f"frames (the first: {r.skipped_why})", file=sys.stderr)


def _report_ulog(args: argparse.Namespace, r: Any) -> None:
    names = ", ".join(f"{n} {k:,}" for n, k in sorted(r.counts.items()))
    print(f"{args.input} -> {args.output}: {r.messages:,} MAVLink messages ({names}) from "
          f"{(r.last_us - r.first_us) / 1e6:.3f} s of PX4 boot time ({r.first_us / 1e6:.3f}-{r.last_us / 1e6:.3f} s); "
          f"log time = {r.clock.describe()} + the sample's timestamp")
    if r.t0_boot_s is None:
        print(f"gcs convert: warning: {args.input} has no vehicle_local_position: gcs analyse cannot score "
              f"{args.output}", file=sys.stderr)
    else:
        print(f"gcs analyse {args.output}: vehicle time 0 = PX4 boot {r.t0_boot_s:.3f} s (the first "
              f"vehicle_local_position); a ULog has no /gcs/events"
              f"{'' if r.counts.get('WIND_COV') else ' or WIND_COV'}: give --objective E,N,U and --window T0:T1, "
              f"else it scores against 1,1,1 over the whole record")
    _warn_ulog_loss(args.input, r)


def _warn_ulog_loss(src: Path, r: Any) -> None:
    loss, sc = r.loss, r.loss.scan
    if loss.truncated:
        print(f"gcs convert: warning: {src} is truncated: its last message is cut off at byte {sc.cut_at:,} of "
              f"{sc.file_bytes:,}; converted what was logged before it (up to PX4 boot {r.last_us / 1e6:.3f} s), "
              f"what PX4 logged after that is not in the file", file=sys.stderr)
    if loss.damaged:
        where = (f": {sc.skipped_bytes:,} bytes in {sc.skipped_runs} stretch(es) skipped to the next sync marker, "
                 f"the first at byte {sc.first_skip:,}" if sc.skipped_runs else "")
        print(f"gcs convert: warning: {src} is damaged{where}; pyulog skipped the messages it could not read "
              f"and converted the rest", file=sys.stderr)
    for note in loss.notes:
        print(f"gcs convert: warning: {src}: {note}", file=sys.stderr)
    if loss.dropouts:
        print(f"gcs convert: warning: {src}: PX4's logger dropped data {loss.dropouts} time(s), "
              f"{loss.dropout_ms:,} ms in all (its buffer overflowed): those samples were never logged",
              file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    """``gcs convert``: returns the exit status (0 done, 2 bad input or output)."""
    from gcs.convert.core import mcap_to_tlog, tlog_to_mcap
    from gcs.convert.errors import ConvertError
    from gcs.convert.ulog import ulog_to_mcap
    from gcs.recorder.writer import RecorderError

    try:
        fmt_in, _ = _check_paths(args)
        if fmt_in == "ulg":
            _report_ulog(args, ulog_to_mcap(args.input, args.output, overwrite=args.force))
        elif fmt_in == "tlog":
            _report_tlog(args, tlog_to_mcap(args.input, args.output, gcs_sysid=args.gcs_sysid,
                                            overwrite=args.force))
        else:
            _report_mcap(args, mcap_to_tlog(args.input, args.output, overwrite=args.force))
    except _Refused as exc:
        return _fail(str(exc))
    except ConvertError as exc:
        return _fail(f"IN {args.input}: {exc}")
    except FileExistsError:
        return _fail(f"OUT {args.output} exists (use --force to overwrite)")
    except (OSError, RecorderError) as exc:
        return _fail(f"{type(exc).__name__}: {exc}")
    return 0


def _fail(message: str) -> int:
    print(f"gcs convert: error: {message}", file=sys.stderr)
    return 2
