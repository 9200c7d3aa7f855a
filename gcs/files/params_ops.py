"""Parameter diff and load: a file against a vehicle (or another file), pure comparisons plus one async load.

Values are compared as the vehicle holds them: REAL32 rounded to float32 (a file's ``0.1`` equals the vehicle's
0.1f), integers exactly. :func:`load_params` sets, one at a time through ``gcs.client``'s params service (which
waits for each PARAM_VALUE echo), every parameter that differs, and reports every entry of the file, none left out:

====================  ===========================================================================
``set``               it differed and the vehicle confirmed the new value
``unchanged``         the vehicle already holds it
``unknown``           the vehicle (that component) has no parameter of that name
``out-of-type``       the file's type is not the vehicle's, or the value does not fit the vehicle's type
``refused``           the vehicle refused it (PARAM_ERROR, or its old value echoed back)
``no-answer``         no echo within the client's bound (the value on the vehicle is unknown)
====================  ===========================================================================
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Protocol

from gcs.files.params_file import ParamEntry, check_value, is_float_type, type_name

AUTOPILOT = 1

SET, UNCHANGED, UNKNOWN, OUT_OF_TYPE, REFUSED, NO_ANSWER = (
    "set", "unchanged", "unknown", "out-of-type", "refused", "no-answer")
LOAD_STATUSES = (SET, UNCHANGED, UNKNOWN, OUT_OF_TYPE, REFUSED, NO_ANSWER)
SAME, DIFFERS, ONLY_LEFT, ONLY_RIGHT = "same", "differs", "only-left", "only-right"
DIFF_STATUSES = (SAME, DIFFERS, ONLY_LEFT, ONLY_RIGHT)


def f32(x: float) -> float:
    try:
        return float(struct.unpack("<f", struct.pack("<f", x))[0])
    except OverflowError:
        return x


def same_value(a: float, b: float, ptype: int | None) -> bool:
    """Equal as a parameter of ``ptype`` holds them (float32 for REAL32 and unknown types)."""
    return f32(a) == f32(b) if is_float_type(ptype) else int(a) == int(b)


@dataclass(frozen=True)
class ParamSet:
    """Values of one side of a comparison: (compid, name) -> (value, MAV_PARAM_TYPE or None)."""

    label: str
    values: Mapping[tuple[int, str], tuple[float, int | None]]

    @classmethod
    def from_entries(cls, label: str, entries: Iterable[ParamEntry]) -> ParamSet:
        return cls(label, {e.key: (e.value, e.ptype) for e in entries})


@dataclass(frozen=True)
class DiffRow:
    name: str
    compid: int
    status: str
    left: float | None
    right: float | None
    left_type: str
    right_type: str


def diff_params(left: ParamSet, right: ParamSet) -> list[DiffRow]:
    """Every parameter of either side, sorted by (compid, name), with its status (``DIFF_STATUSES``)."""
    rows = []
    for key in sorted(set(left.values) | set(right.values)):
        lv, rv = left.values.get(key), right.values.get(key)
        if lv is None or rv is None:
            status = ONLY_RIGHT if lv is None else ONLY_LEFT
        else:
            ptype = rv[1] if rv[1] is not None else lv[1]
            status = SAME if same_value(lv[0], rv[0], ptype) else DIFFERS
        rows.append(DiffRow(name=key[1], compid=key[0], status=status, left=None if lv is None else lv[0],
                            right=None if rv is None else rv[0], left_type=type_name(lv[1] if lv else None),
                            right_type=type_name(rv[1] if rv else None)))
    return rows


def diff_document(left: ParamSet, right: ParamSet, rows: Sequence[DiffRow]) -> dict[str, Any]:
    """The JSON of ``gcs params diff --json``: ``left``, ``right`` (labels), ``counts`` per status, ``rows``."""
    return {"left": left.label, "right": right.label,
            "counts": {s: sum(r.status == s for r in rows) for s in DIFF_STATUSES},
            "rows": [asdict(r) for r in rows]}


# ------------------------------------------------------------------------------------------------- load

@dataclass(frozen=True)
class LoadResult:
    name: str
    compid: int
    status: str
    value: float
    before: float | None
    line: int
    reason: str = ""


class ParamVehicle(Protocol):
    """What :func:`load_params` needs of ``gcs.client.Vehicle``."""

    async def get_all_params(self, *, component: int | None = None) -> dict[str, float]: ...

    async def set_param(self, name: str, value: float, *, component: int | None = None) -> None: ...

    def param_type(self, name: str, *, component: int | None = None) -> int | None: ...


def plan_entry(entry: ParamEntry, current: Mapping[str, float] | None, vtype: int | None) -> LoadResult | None:
    """The result an entry gets without sending anything, or None when it must be set. ``current``: the
    vehicle's values of the entry's component (None: that component's list could not be read)."""
    def result(status: str, reason: str = "", before: float | None = None) -> LoadResult:
        return LoadResult(entry.name, entry.compid, status, entry.value, before, entry.line, reason)

    if current is None or entry.name not in current:
        return result(UNKNOWN, "no such parameter on the vehicle" if current is not None
                      else f"component {entry.compid} did not list its parameters")
    before = current[entry.name]
    if entry.ptype is not None and vtype is not None and entry.ptype != vtype:
        return result(OUT_OF_TYPE, f"file says {type_name(entry.ptype)}, vehicle has {type_name(vtype)}", before)
    why = check_value(entry.value, vtype)
    if why is not None:
        return result(OUT_OF_TYPE, why, before)
    if same_value(entry.value, before, vtype):
        return result(UNCHANGED, before=before)
    return None


async def vehicle_values(vehicle: ParamVehicle, compids: Iterable[int],
                         errors: dict[int, str] | None = None) -> dict[int, dict[str, float] | None]:
    """Each component's parameter list (None for a component whose list failed; its reason in ``errors``)."""
    from gcs.client import GcsError

    out: dict[int, dict[str, float] | None] = {}
    for compid in sorted(set(compids)):
        try:
            out[compid] = await vehicle.get_all_params(component=None if compid == AUTOPILOT else compid)
        except GcsError as exc:
            out[compid] = None
            if errors is not None:
                errors[compid] = str(exc)
    return out


async def load_params(vehicle: ParamVehicle, entries: Sequence[ParamEntry], *, dry_run: bool = False,
                      on_result: Callable[[LoadResult], None] | None = None) -> list[LoadResult]:
    """Set every entry that differs from the vehicle, in file order; one result per entry (see the module
    docstring). ``dry_run``: send no PARAM_SET, and report what would be set as ``set`` with reason
    ``dry run``. ``on_result`` is called as each result is known (a progress display)."""
    from gcs.client import ParamError

    lists = await vehicle_values(vehicle, (e.compid for e in entries))
    results = []
    for e in entries:
        component = None if e.compid == AUTOPILOT else e.compid
        current = lists[e.compid]
        vtype = vehicle.param_type(e.name, component=component) if current is not None else None
        res = plan_entry(e, current, vtype)
        if res is None and dry_run:
            res = LoadResult(e.name, e.compid, SET, e.value, current[e.name] if current else None, e.line,
                             "dry run")
        if res is None:
            before = current[e.name] if current else None
            try:
                await vehicle.set_param(e.name, e.value, component=component)
            except ParamError as exc:
                status = NO_ANSWER if "no answer" in str(exc) else REFUSED
                res = LoadResult(e.name, e.compid, status, e.value, before, e.line, str(exc))
            else:
                res = LoadResult(e.name, e.compid, SET, e.value, before, e.line)
        results.append(res)
        if on_result is not None:
            on_result(res)
    return results


def load_counts(results: Sequence[LoadResult]) -> dict[str, int]:
    return {s: sum(r.status == s for r in results) for s in LOAD_STATUSES}


def load_document(path: str, results: Sequence[LoadResult]) -> dict[str, Any]:
    """The JSON of ``gcs params load --json``: ``file``, ``counts`` per status, ``results`` (file order)."""
    return {"file": path, "counts": load_counts(results), "results": [asdict(r) for r in results]}
