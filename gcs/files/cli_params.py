"""``gcs params save FILE | load FILE | diff FILE [OTHER]``: parameter files against a vehicle (or two files).

* ``save FILE``: download every parameter of the autopilot and write FILE in the format its extension names
  (``.params`` QGroundControl, ``.parm`` / ``.param`` MAVProxy).
* ``load FILE [--dry-run] [--json PATH|-]``: read FILE whole (any bad line: one error line, exit 2, nothing
  sent), then set each parameter that differs, confirmed one by one; one line per parameter not unchanged,
  then the counts. Exit 0 when every entry is ``set`` or ``unchanged``, 1 otherwise.
* ``diff FILE [OTHER] [--all] [--json PATH|-]``: FILE against the vehicle, or against OTHER (no vehicle).
  Exit 0 when nothing differs, 1 when something does (as ``diff``).
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path
from typing import Any

from gcs.files.cli_common import add_connect_args, check_connect_args, connect, emit_json, fail, json_target_problem


def register(sub: Any) -> None:
    p = sub.add_parser("params", help="save, load or diff parameter files (QGroundControl .params, MAVProxy)")
    verbs = p.add_subparsers(dest="verb", metavar="VERB", parser_class=type(p))
    save = verbs.add_parser("save", help="download the vehicle's parameters into FILE (.params, .parm)")
    save.add_argument("file", type=Path, metavar="FILE")
    load = verbs.add_parser("load", help="set the vehicle's parameters from FILE (any supported format)")
    load.add_argument("file", type=Path, metavar="FILE")
    load.add_argument("--dry-run", action="store_true", help="compare and report, send no PARAM_SET")
    diff = verbs.add_parser("diff", help="FILE against the vehicle, or against OTHER")
    diff.add_argument("file", type=Path, metavar="FILE")
    diff.add_argument("other", type=Path, metavar="OTHER", nargs="?", default=None)
    diff.add_argument("--all", action="store_true", help="list equal parameters too")
    for q in (save, load, diff):
        add_connect_args(q)
        q.set_defaults(func=run, parser=q)
    for q in (load, diff):
        q.add_argument("--json", metavar="PATH", default=None, help="write the result as JSON to PATH ('-' = stdout)")
    p.set_defaults(func=lambda args: fail(p, "missing verb (expected: save, load or diff)"), parser=p)


def run(args: argparse.Namespace) -> int:
    from gcs.files import FileFormatError, param_format_for, read_params

    parser = args.parser
    bad = json_target_problem(getattr(args, "json", None))
    if bad is None and not (args.verb == "diff" and args.other is not None):
        bad = check_connect_args(args)
    if bad:
        return fail(parser, bad)
    try:
        if args.verb == "save":
            fmt = param_format_for(args.file)
            if not args.file.parent.is_dir():
                return fail(parser, f"directory {args.file.parent} does not exist")
            return asyncio.run(_save(args, fmt))
        pfile = read_params(args.file)
        other = read_params(args.other) if args.verb == "diff" and args.other is not None else None
    except (FileFormatError, ValueError) as exc:
        return fail(parser, str(exc))
    if args.verb == "load":
        return asyncio.run(_load(args, pfile))
    return asyncio.run(_diff(args, pfile, other))


async def _vehicle_entries(v: Any, compids: set[int]) -> list[Any]:
    from gcs.files.params_file import ParamEntry
    from gcs.files.params_ops import AUTOPILOT, vehicle_values

    errors: dict[int, str] = {}
    lists = await vehicle_values(v, compids | {AUTOPILOT}, errors)
    if lists.get(AUTOPILOT) is None:
        from gcs.client import ParamError

        raise ParamError(errors.get(AUTOPILOT, "parameter list failed"))
    out = []
    for compid, values in lists.items():
        comp = None if compid == AUTOPILOT else compid
        for name, value in (values or {}).items():
            out.append(ParamEntry(name, value, v.param_type(name, component=comp), compid, v.sysid or 1))
    return out


async def _save(args: argparse.Namespace, fmt: str) -> int:
    from gcs.client import GcsError
    from gcs.files import write_params

    try:
        async with await connect(args) as v:
            entries = await _vehicle_entries(v, set())
    except (GcsError, OSError) as exc:
        print(f"gcs params save: {exc}", file=sys.stderr)
        return 1
    write_params(args.file, entries, fmt, sysid=entries[0].sysid if entries else 1)
    print(f"saved {len(entries)} parameters to {args.file} ({fmt})")
    return 0


def _print_result(r: Any) -> None:
    from gcs.files.params_ops import UNCHANGED

    if r.status != UNCHANGED:
        before = "?" if r.before is None else f"{r.before:g}"
        why = f"  ({r.reason})" if r.reason else ""
        print(f"{r.status:<11} {r.name:<16} {before} -> {r.value:g}{why}", flush=True)


async def _load(args: argparse.Namespace, pfile: Any) -> int:
    from gcs.client import GcsError
    from gcs.files.params_ops import SET, UNCHANGED, load_counts, load_document, load_params

    quiet = args.json == "-"
    try:
        async with await connect(args) as v:
            results = await load_params(v, pfile.entries, dry_run=args.dry_run,
                                        on_result=None if quiet else _print_result)
    except (GcsError, OSError) as exc:
        print(f"gcs params load: {exc}", file=sys.stderr)
        return 1
    counts = load_counts(results)
    summary = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
    print(f"{pfile.path} ({pfile.format}, {len(results)} parameters): {summary}"
          f"{' (dry run: nothing sent)' if args.dry_run else ''}", file=sys.stderr if quiet else sys.stdout)
    if args.json is not None:
        emit_json(args.json, load_document(pfile.path, results) | {"dry_run": args.dry_run})
    return 0 if all(r.status in (SET, UNCHANGED) for r in results) else 1


def print_diff(rows: Any, left: str, right: str, show_all: bool) -> None:
    from gcs.files.params_ops import SAME

    shown = [r for r in rows if show_all or r.status != SAME]
    print(f"{'name':<16} {'comp':>4}  {left[:20]:>20}  {right[:20]:>20}  status")
    for r in shown:
        lv = "-" if r.left is None else f"{r.left:g}"
        rv = "-" if r.right is None else f"{r.right:g}"
        print(f"{r.name:<16} {r.compid:>4}  {lv:>20}  {rv:>20}  {r.status}")


async def _diff(args: argparse.Namespace, pfile: Any, other: Any) -> int:
    from gcs.client import GcsError
    from gcs.files.params_ops import SAME, ParamSet, diff_document, diff_params

    left = ParamSet.from_entries(str(args.file), pfile.entries)
    if other is not None:
        right = ParamSet.from_entries(str(args.other), other.entries)
    else:
        try:
            async with await connect(args) as v:
                entries = await _vehicle_entries(v, {e.compid for e in pfile.entries})
        except (GcsError, OSError) as exc:
            print(f"gcs params diff: {exc}", file=sys.stderr)
            return 2
        right = ParamSet.from_entries(f"vehicle {args.connect}", entries)
    rows = diff_params(left, right)
    doc = diff_document(left, right, rows)
    if args.json != "-":
        print_diff(rows, "file" if other is None else str(args.file), "vehicle" if other is None else str(args.other),
                   args.all)
        print(", ".join(f"{n} {s}" for s, n in doc["counts"].items()))
    if args.json is not None:
        emit_json(args.json, doc)
    return 0 if all(r.status == SAME for r in rows) else 1
