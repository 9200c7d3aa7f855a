"""``sim-vehicle reproduce all`` and ``reproduce SCENARIO --report DIR`` (argv is parsed in ``sim_vehicle.cli``).

The printed tables and ``--json`` of one scenario are what ``reproduce SCENARIO`` prints and writes without
``--report`` (the same document: ``--model`` gives the model document); ``all --json`` writes the report document.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from typing import Any

from controllers.errors import ControllerParamError
from sim_vehicle.paper.report import SCENARIO_ORDER, ReportRequest, build_report, write_report
from sim_vehicle.paper.reproduce import format_table, to_json_text
from sim_vehicle.paper.sim1_table3 import format_models


def command_line(args: argparse.Namespace, laws: tuple[str, ...]) -> str:
    """The command as the page states it (every option that changes a number, normalised)."""
    parts = ["sim-vehicle reproduce", args.scenario, "--law", ",".join(laws), "--seed", str(args.seed)]
    if args.preset is not None:
        parts += ["--preset", str(args.preset)]
    if args.duration is not None:
        parts += ["--duration", f"{args.duration:g}"]
    if args.model is not None:
        parts += ["--model", ",".join(m.label for group in args.model for m in group)]
    if args.report is not None:
        parts += ["--report", str(args.report)]
    return " ".join(parts)


def _scenario_json(doc: dict[str, Any], scenario: str, models: bool) -> dict[str, Any]:
    if scenario == "sim1":
        return doc["sim1_models"] if models else doc["sim1"]  # type: ignore[no-any-return]
    if scenario == "exp1":
        return doc["exp1"][doc["presets"]["exp1"][0]]  # type: ignore[no-any-return]
    return doc[scenario]  # type: ignore[no-any-return]


def reproduce_report(args: argparse.Namespace, laws: tuple[str, ...]) -> int:
    from sim_vehicle.cli import check_models

    check_models(args)
    models = tuple(m for group in args.model for m in group) if args.model is not None else None
    if models is not None and "pid" in laws:
        raise ControllerParamError("--model compares the paper's laws csmc, tsta, astrl; pid has no Table 3 row")
    scenarios = SCENARIO_ORDER if args.scenario == "all" else (args.scenario,)
    req = ReportRequest(scenarios, laws, args.preset, args.seed, args.duration, models, command_line(args, laws))
    fig_dir = args.report if args.report is not None else args.plot
    doc = build_report(req, fig_dir)
    to_stdout = args.json is not None and str(args.json) == "-"
    out = sys.stderr if to_stdout else sys.stdout
    for sc in scenarios:
        if sc == "sim1":
            print(format_table(doc["sim1"]), file=out)
            if models is not None and doc["sim1_models"] is not None:
                print(format_models(doc["sim1_models"]), file=out)
        elif sc == "sim2":
            print(format_table(doc["sim2"]), file=out)
        else:
            for p in doc["presets"]["exp1"]:
                print(format_table(doc["exp1"][p]), file=out)
    verdict = {True: "holds", False: "does not hold", None: "not decided"}
    for c in doc["claims"]:
        print(f"  {c['scenario']}: {c['claim']}: {verdict[c['holds']]} ({c['evidence']})", file=out)
    if args.json is not None:
        text = to_json_text(doc if args.scenario == "all" else _scenario_json(doc, args.scenario, models is not None))
        if to_stdout:
            sys.stdout.write(text)
        else:
            args.json.write_text(text)
            print(f"wrote {args.json}", file=out)
    names = [n for sc in scenarios for n in doc["figures"].get(sc, [])]
    if args.plot is not None and args.report is not None and args.plot.resolve() != args.report.resolve():
        for n in names:  # drawn once, into the report's directory
            shutil.copyfile(args.report / n, args.plot / n)
    if args.plot is not None:
        for n in names:
            print(f"wrote {args.plot / n}", file=out)
    if args.report is not None:
        for path in write_report(doc, args.report):
            print(f"wrote {path}", file=out)
    return 0
