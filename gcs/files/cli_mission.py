"""``gcs mission save FILE | load FILE | convert IN OUT``: plan files against a vehicle, or between formats.

* ``save FILE``: download the vehicle's mission (and its geofence and rally points where the client can) and
  write FILE as its extension says (``.plan``; ``.waypoints`` / ``.txt`` = QGC WPL 110, mission only), with the
  vehicle's HOME_POSITION as the planned home.
* ``load FILE [--json PATH|-]``: read FILE whole (a bad file: one error line, exit 2, nothing sent), then
  upload its mission (and fence / rally where the client can). Exit 0 when everything in the file was
  uploaded, 1 when something was not (said on stderr, counted in the JSON's ``skipped``).
* ``convert IN OUT``: between formats, no vehicle. Fence and rally items do not fit QGC WPL: converting a
  plan that has them to WPL is refused (exit 2) unless ``--mission-only``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import inspect
import sys
from pathlib import Path
from typing import Any

from gcs.files.cli_common import add_connect_args, check_connect_args, connect, emit_json, fail, json_target_problem
from gcs.files.wpl import HOME_AUTO, HOME_FIRST_LINE, HOME_MODES, HOME_NONE


def register(sub: Any) -> None:
    p = sub.add_parser("mission", help="save, load or convert plan files (QGroundControl .plan, QGC WPL 110)")
    verbs = p.add_subparsers(dest="verb", metavar="VERB", parser_class=type(p))
    save = verbs.add_parser("save", help="download the vehicle's plan into FILE (.plan, .waypoints, .txt)")
    save.add_argument("file", type=Path, metavar="FILE")
    load = verbs.add_parser("load", help="upload FILE's plan to the vehicle")
    load.add_argument("file", type=Path, metavar="FILE")
    load.add_argument("--json", metavar="PATH", default=None, help="write the result as JSON to PATH ('-' = stdout)")
    conv = verbs.add_parser("convert", help="convert a plan file to another format (no vehicle)")
    conv.add_argument("file", type=Path, metavar="IN")
    conv.add_argument("out", type=Path, metavar="OUT")
    conv.add_argument("--mission-only", action="store_true", help="drop fence and rally items when OUT is WPL")
    for q in (save, load):
        add_connect_args(q)
    for q in (save, load, conv):
        q.add_argument("--wpl-home", choices=HOME_MODES, default=None,
                       help="QGC WPL line 0: read as home when it looks like one (auto, the default for reading), "
                            "always (first-line, the default for writing) or never (none: MAVProxy with a PX4 "
                            "vehicle)")
        q.set_defaults(func=run, parser=q)
    p.set_defaults(func=lambda args: fail(p, "missing verb (expected: save, load or convert)"), parser=p)


def run(args: argparse.Namespace) -> int:
    from gcs.files import FileFormatError, plan_format_for, read_any_plan

    parser = args.parser
    read_home = args.wpl_home or HOME_AUTO
    write_home = args.wpl_home or HOME_FIRST_LINE
    if args.verb in ("save", "convert") and args.wpl_home == HOME_AUTO:
        return fail(parser, "--wpl-home auto is for reading; write with first-line or none")
    target = args.file if args.verb == "save" else getattr(args, "out", None)
    try:
        fmt = plan_format_for(target) if target is not None else None
    except ValueError as exc:
        return fail(parser, str(exc))
    if target is not None and not target.parent.is_dir():
        return fail(parser, f"directory {target.parent} does not exist")
    bad = json_target_problem(getattr(args, "json", None)) or (check_connect_args(args) if args.verb != "convert"
                                                              else None)
    if bad:
        return fail(parser, bad)
    if args.verb == "save":
        assert fmt is not None
        return asyncio.run(_save(args, fmt, write_home))
    try:
        plan = read_any_plan(args.file, wpl_home=read_home)
    except FileFormatError as exc:
        return fail(parser, str(exc))
    if args.verb == "load":
        return asyncio.run(_load(args, plan, whole_plan=plan_format_for(args.file) == "plan"))
    assert fmt is not None
    return _convert(args, plan, fmt, write_home)


def _convert(args: argparse.Namespace, plan: Any, fmt: str, home: str) -> int:
    from dataclasses import replace

    from gcs.files import format_plan, lost_in
    from gcs.files.errors import write_text_atomic

    lost = lost_in(plan, fmt)
    if lost and not args.mission_only:
        return fail(args.parser, f"{lost}; or pass --mission-only")
    if lost:
        plan = replace(plan, fence=(), rally=())
    try:
        text = format_plan(plan, fmt, wpl_home=home)
    except ValueError as exc:
        return fail(args.parser, str(exc))
    write_text_atomic(args.out, text)
    c = plan.counts()
    print(f"wrote {args.out}: {c['mission']} mission, {c['fence']} fence, {c['rally']} rally items")
    return 0


def typed_service(v: Any) -> bool:
    """Whether this client's mission service takes ``mission_type=`` (fence and rally transfers)."""
    return "mission_type" in inspect.signature(v.mission.upload).parameters


async def _home_position(v: Any, timeout_s: float) -> Any:
    """The vehicle's HOME_POSITION: streamed at 0.5 Hz by ours (PX4 sends it on change), so a save right after
    connecting may not have it yet: ask for it (MAV_CMD_REQUEST_MESSAGE 242) and wait at most ``timeout_s``."""
    from gcs.client import GcsError
    from link.dialect import mav

    if v.state.home is not None:
        return v.state.home
    with contextlib.suppress(GcsError):
        await v.commands.command(mav.MAV_CMD_REQUEST_MESSAGE, float(mav.MAVLINK_MSG_ID_HOME_POSITION))
    deadline = asyncio.get_running_loop().time() + timeout_s
    while v.state.home is None and asyncio.get_running_loop().time() < deadline:
        await asyncio.sleep(0.05)
    return v.state.home


async def _save(args: argparse.Namespace, fmt: str, home: str) -> int:
    from gcs.client import GcsError
    from gcs.files import Plan, format_plan, lost_in
    from gcs.files.errors import write_text_atomic
    from link.mission import FENCE, RALLY

    note = ""
    try:
        async with await connect(args) as v:
            mission = await v.download_mission()
            fence: list[Any] = []
            rally: list[Any] = []
            if fmt != "wpl" and typed_service(v):
                fence = await v.mission.download(mission_type=FENCE)
                rally = await v.mission.download(mission_type=RALLY)
            elif fmt != "wpl":
                note = " (geofence and rally points not downloaded: this client transfers missions only)"
            h = await _home_position(v, args.timeout)
    except (GcsError, OSError) as exc:
        print(f"gcs mission save: {exc}", file=sys.stderr)
        return 1
    plan = Plan(mission=tuple(mission), fence=tuple(fence), rally=tuple(rally),
                home=None if h is None else (h.lat_deg, h.lon_deg, h.alt_m))
    if fmt == "wpl" and home == HOME_FIRST_LINE and plan.home is None:
        note += f" (no HOME_POSITION within {args.timeout:g} s: no home line written)"
    elif fmt != "wpl" and plan.home is None:
        note += f" (no HOME_POSITION within {args.timeout:g} s: plannedHomePosition written as 0, 0, 0)"
    assert lost_in(plan, fmt) is None
    write_text_atomic(args.file, format_plan(plan, fmt, wpl_home=home))
    c = plan.counts()
    print(f"saved {args.file}: {c['mission']} mission, {c['fence']} fence, {c['rally']} rally items{note}")
    return 0


async def _load(args: argparse.Namespace, plan: Any, *, whole_plan: bool = False) -> int:
    """Upload the file's mission, then its fence and rally points. A ``.plan`` is the whole plan, as QGC uploads
    it: an empty geoFence / rallyPoints section clears the vehicle's; a WPL file holds a mission only and leaves
    the vehicle's fence and rally points as they are."""
    from gcs.client import GcsError
    from link.mission import FENCE, RALLY

    uploaded = {"mission": 0, "fence": 0, "rally": 0}
    skipped = {"mission": 0, "fence": 0, "rally": 0}
    cleared: list[str] = []
    info = sys.stderr if args.json == "-" else sys.stdout
    try:
        async with await connect(args) as v:
            await v.upload_mission(list(plan.mission))
            uploaded["mission"] = len(plan.mission)
            for kind, items, mtype in (("fence", plan.fence, FENCE), ("rally", plan.rally, RALLY)):
                if not items and not whole_plan:
                    continue
                if not typed_service(v):
                    skipped[kind] = len(items)
                elif items:
                    await v.mission.upload(list(items), mission_type=mtype)
                    uploaded[kind] = len(items)
                else:
                    await v.mission.clear(mission_type=mtype)
                    cleared.append(kind)
    except (GcsError, OSError) as exc:
        done = ", ".join(f"{n} {k}" for k, n in uploaded.items() if n) or "nothing"
        print(f"gcs mission load: {exc} (uploaded before that: {done})", file=sys.stderr)
        return 1
    gone = f"; cleared the vehicle's {' and '.join(cleared)} (none in the plan)" if cleared else ""
    print(f"uploaded {args.file}: {uploaded['mission']} mission, {uploaded['fence']} fence, "
          f"{uploaded['rally']} rally items{gone}", file=info)
    if any(skipped.values()):
        print(f"gcs mission load: NOT uploaded: {skipped['fence']} fence and {skipped['rally']} rally items "
              "(this client transfers missions only)", file=sys.stderr)
    if args.json is not None:
        emit_json(args.json, {"file": str(args.file), "uploaded": uploaded, "skipped": skipped, "cleared": cleared,
                              "home": list(plan.home) if plan.home else None})
    return 1 if any(skipped.values()) else 0


__all__ = ["HOME_NONE", "register", "run", "typed_service"]
