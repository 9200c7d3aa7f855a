"""The TUI's file keys: parameters (params screen ``w`` save, ``o`` load, ``D`` diff) and plans (mission screen
``w`` save, ``o`` open), over ``gcs.files``.

Each asks for a path in a :class:`~gcs.tui.forms.FormScreen` (Enter submits); the format follows the
extension on saving (``.params`` / ``.parm`` / ``.param``; ``.plan`` / ``.waypoints`` / ``.txt``) and the
content on reading. A file that does not parse is refused in the form, with its ``PATH:LINE: reason``, and
nothing is sent. Loading parameters sets only those that differ, each confirmed by the vehicle, and the
screen's message line gives the counts per result (``gcs.files.params_ops``); the diff opens a table of the
parameters that differ.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.screen import ModalScreen
from textual.widgets import DataTable, Static

from gcs.files import FileFormatError, param_format_for, plan_format_for, read_any_plan, read_params
from gcs.files.params_file import ParamEntry
from gcs.files.params_ops import SAME, DiffRow, ParamSet, diff_params
from gcs.tui.forms import Field, FormScreen

DEFAULT_PARAMS_FILE = "vehicle.params"
DEFAULT_PLAN_FILE = "mission.plan"


def _path(texts: dict[str, str]) -> Path:
    text = texts["path"].strip()
    if not text:
        raise ValueError("path: empty")
    return Path(text).expanduser()


def parse_save_path(texts: dict[str, str], format_for: Callable[[Path], str]) -> tuple[Path, str]:
    """Form -> (path, format) for saving; ValueError (one line) for an unknown extension or a missing folder."""
    path = _path(texts)
    fmt = format_for(path)
    if not path.parent.is_dir():
        raise ValueError(f"directory {path.parent} does not exist")
    if path.is_dir():
        raise ValueError(f"{path} is a directory")
    return path, fmt


def parse_params_file(texts: dict[str, str]) -> Any:
    """Form -> a parsed ParamFile; ValueError with ``PATH:LINE: reason`` when it does not parse."""
    try:
        return read_params(_path(texts))
    except FileFormatError as exc:
        raise ValueError(str(exc)) from None


def parse_plan_file(texts: dict[str, str]) -> Any:
    try:
        return read_any_plan(_path(texts))
    except FileFormatError as exc:
        raise ValueError(str(exc)) from None


def path_form(title: str, initial: str, parse: Callable[[dict[str, str]], Any], button: str) -> FormScreen:
    return FormScreen(title, [Field("path", "file", initial)], parse, buttons=[("ok", button)])


def params_save_form(initial: str = DEFAULT_PARAMS_FILE) -> FormScreen:
    return path_form("Save parameters (.params QGC, .parm MAVProxy)", initial,
                     lambda t: parse_save_path(t, param_format_for), "Save")


def params_open_form(title: str, initial: str = DEFAULT_PARAMS_FILE) -> FormScreen:
    return path_form(title, initial, parse_params_file, "Open")


def plan_save_form(initial: str = DEFAULT_PLAN_FILE) -> FormScreen:
    return path_form("Save plan (.plan QGC, .waypoints/.txt WPL)", initial,
                     lambda t: parse_save_path(t, plan_format_for), "Save")


def plan_open_form(initial: str = DEFAULT_PLAN_FILE) -> FormScreen:
    return path_form("Open plan (.plan, QGC WPL 110)", initial, parse_plan_file, "Open")


def entries_of(values: dict[str, float], component_of: dict[str, int], type_of: Callable[[str, int], int | None],
               sysid: int) -> list[ParamEntry]:
    """The params screen's list as file entries (types as the vehicle reported them)."""
    return [ParamEntry(name, value, type_of(name, component_of.get(name, 1)), component_of.get(name, 1), sysid)
            for name, value in values.items()]


def diff_rows(file_entries: Any, label: str, vehicle_entries: list[ParamEntry]) -> list[DiffRow]:
    return diff_params(ParamSet.from_entries(label, file_entries), ParamSet.from_entries("vehicle", vehicle_entries))


_DIFF_ORDER = {"differs": 0, "only-left": 1, "only-right": 2}
_DIFF_LABEL = {"differs": "differs", "only-left": "only in file", "only-right": "only on vehicle"}


class DiffScreen(ModalScreen[None]):
    """The parameters that differ between a file and the vehicle; Escape closes."""

    BINDINGS = [Binding("escape,q", "close", "Close")]

    DEFAULT_CSS = """
    DiffScreen { align: center middle; }
    DiffScreen > DataTable { width: 78; max-width: 100%; height: 1fr; max-height: 18; border: thick $primary; }
    DiffScreen > Static { width: 78; max-width: 100%; height: 2; background: $surface; padding: 0 1; }
    """

    def __init__(self, title: str, rows: list[DiffRow]) -> None:
        super().__init__()
        self.diff_title = title
        self.rows = rows

    def compose(self) -> ComposeResult:
        yield DataTable(id="diff", cursor_type="row", zebra_stripes=True)
        counts = {s: sum(r.status == s for r in self.rows) for s in ("differs", "only-left", "only-right", SAME)}
        yield Static(f"{counts['differs']} differ, {counts['only-left']} only in the file, "
                     f"{counts['only-right']} only on the vehicle, {counts[SAME]} equal   (Escape: close)",
                     markup=False)

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        table.border_title = self.diff_title
        table.add_columns("name", "file", "vehicle", "status")
        # what differs first, then what only the file has, then what only the vehicle has (a partial file's
        # many vehicle-only rows no longer bury the few that differ)
        for r in sorted((r for r in self.rows if r.status != SAME), key=lambda r: _DIFF_ORDER.get(r.status, 9)):
            table.add_row(r.name, "-" if r.left is None else f"{r.left:g}",
                          "-" if r.right is None else f"{r.right:g}", _DIFF_LABEL.get(r.status, r.status))
        table.focus()

    def action_close(self) -> None:
        self.dismiss(None)


# ------------------------------------------------------------------------------------------------ params screen

def _vehicle_entries(screen: Any) -> list[ParamEntry]:
    v = screen.session.vehicle
    return entries_of(screen.values, screen.component_of,
                      lambda name, comp: v.param_type(name, component=comp) if v is not None else None,
                      v.sysid if v is not None and v.sysid else 1)


def save_params(screen: Any) -> None:
    """``w`` on the params screen: the list as shown (downloaded when the screen opened, or ``r``)."""
    from gcs.files import write_params

    if not screen.values:
        screen.say("no parameters to save (not downloaded yet: r)")
        return

    def done(result: tuple[str, Any] | None) -> None:
        if result is None:
            return
        path, fmt = result[1]
        try:
            write_params(path, _vehicle_entries(screen), fmt, sysid=_vehicle_entries(screen)[0].sysid)
        except OSError as exc:
            screen.say(f"save failed: {exc}")
            return
        screen.say(f"saved {len(screen.values)} parameters to {path} ({fmt})")

    screen.app.push_screen(params_save_form(), done)


def load_params_file(screen: Any) -> None:
    """``o`` on the params screen: set every parameter of a file that differs, then reload the list."""
    from gcs.client import GcsError
    from gcs.files.params_ops import load_counts, load_params

    def done(result: tuple[str, Any] | None) -> None:
        v = screen.session.vehicle
        if result is None:
            return
        if v is None:
            screen.say("not connected")
            return
        pfile = result[1]
        screen.say(f"loading {len(pfile.entries)} parameters from {pfile.path}…")

        async def go() -> None:
            try:
                results = await load_params(v, pfile.entries)
            except GcsError as exc:
                screen.say(f"load failed: {exc}")
                return
            counts = ", ".join(f"{n} {s}" for s, n in load_counts(results).items() if n)
            bad = [f"{r.name} {r.status}" for r in results if r.status not in ("set", "unchanged")]
            for r in results:
                if r.status == "set" and r.name in screen.values:
                    screen.values[r.name] = r.value
            screen.redraw()
            screen.say(f"{pfile.path}: {counts}" + (f"\n{'; '.join(bad)[:200]}" if bad else ""))

        screen.run_worker(go(), group="params", exclusive=True, exit_on_error=False)

    screen.app.push_screen(params_open_form("Load parameters from file (sets what differs)"), done)


def diff_params_file(screen: Any) -> None:
    """``D`` on the params screen: a file against the list as shown."""
    def done(result: tuple[str, Any] | None) -> None:
        if result is None:
            return
        if not screen.values:
            screen.say("no parameters to compare with (not downloaded yet: r)")
            return
        pfile = result[1]
        rows = diff_rows(pfile.entries, pfile.path, _vehicle_entries(screen))
        screen.app.push_screen(DiffScreen(f"{pfile.path} vs vehicle", rows))

    screen.app.push_screen(params_open_form("Diff a parameter file against the vehicle"), done)


# ------------------------------------------------------------------------------------------------ mission screen

def _home(screen: Any) -> Any:
    v = screen.session.vehicle
    return v.state.home if v is not None else None


def save_plan(screen: Any) -> None:
    """``w`` on the mission screen: the editor's waypoints as items around the vehicle's home."""
    from gcs.files import Plan, format_plan
    from gcs.files.errors import write_text_atomic

    home = _home(screen)
    if home is None:
        screen.say("save: no HOME_POSITION from the vehicle yet: cannot place the waypoints")
        return
    session = screen.session
    if not screen.plan.waypoints and not session.fence.shapes and not session.rally.points:
        screen.say("save: the plan is empty (n adds a waypoint; v shows the fence and rally views)")
        return

    def done(result: tuple[str, Any] | None) -> None:
        if result is None:
            return
        path, fmt = result[1]
        plan = Plan(mission=tuple(screen.plan.to_items(home)), fence=tuple(session.fence.to_items(home)),
                    rally=tuple(session.rally.to_items(home)), home=(home.lat_deg, home.lon_deg, home.alt_m))
        try:
            write_text_atomic(path, format_plan(plan, fmt))
        except (OSError, ValueError) as exc:
            screen.say(f"save: {exc}")
            return
        screen.say(f"save: {len(plan.mission)} mission, {len(plan.fence)} fence and {len(plan.rally)} rally"
                   f" items to {path} ({fmt})")

    screen.app.push_screen(plan_save_form(), done)


def open_plan(screen: Any) -> None:
    """``o`` on the mission screen: a file's mission into the editor (u uploads it), placed around the
    vehicle's home, else the file's planned home."""
    from gcs.client.state import Home
    from gcs.tui.models import MissionPlan

    def done(result: tuple[str, Any] | None) -> None:
        if result is None:
            return
        plan = result[1]
        home = _home(screen)
        if home is None and plan.home is not None:
            home = Home(*plan.home)
        if home is None:
            screen.say("open: neither the vehicle's HOME_POSITION nor a home in the file: cannot place the items")
            return
        from gcs.tui.fence_models import FencePlan, RallyPlan

        try:
            fence = FencePlan.from_items(list(plan.fence), home)
            rally = RallyPlan.from_items(list(plan.rally), home)
        except ValueError as exc:
            screen.say(f"open: {exc}")
            return
        screen.session.plan = MissionPlan.from_items(list(plan.mission), home)
        screen.session.fence, screen.session.rally = fence, rally
        screen.redraw(select=0)
        extra = f"; {len(fence.shapes)} fence shapes and {len(rally.points)} rally points (v shows them)" \
            if plan.fence or plan.rally else ""
        screen.say(f"open: {len(plan.mission)} items into the editor (u uploads){extra}")

    screen.app.push_screen(plan_open_form(), done)
