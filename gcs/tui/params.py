"""The params screen: every parameter of the vehicle, a search box, edit with validation. Under HIL the
parameters of the component that streams WIND_COV (the bridge, compid 25: `SIM_WIND_*`) are listed too,
with their component in the `comp` column, and set there.

The list comes from PARAM_REQUEST_LIST when the screen opens (``r`` reloads); while it downloads the message
line counts ``received / total`` (PX4 SIH has about 950 parameters), and says how long the download took.
Then each component's parameter metadata is fetched (``gcs.client.metadata``: COMPONENT_METADATA + MAVLink FTP,
as QGroundControl does): the table's unit, range and default columns, a `*` after a value that differs from
its default, an enumeration's name beside its value, and the details line under the table (description, unit,
range, default, values, long text) for the highlighted row; a vehicle without metadata says why there.
Nothing here knows a parameter's name: any vehicle's set is listed. Enter on a row opens a form;
the value is checked here (a finite number; an integer for integer types; with metadata within [min, max]
and, for an enumeration, one of its values, typed as the number or the name) and a refusal is one line in the
form and the message line, with nothing sent; then the vehicle checks it, and its refusal (PARAM_ERROR, or the
old value echoed back) is shown in the message line.
"""

from __future__ import annotations

import time

from textual.app import ComposeResult
from textual.binding import Binding
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header, Input, Static

from gcs.client import GcsError
from gcs.tui import file_dialogs
from gcs.tui import param_meta_view as pmv
from gcs.tui.forms import Field, FormScreen
from gcs.tui.models import parse_number
from gcs.tui.session import Session
from link.component_metadata import ParamMeta
from link.dialect import mav
from link.profile import LAW_PARAM

AUTOPILOT_COMPID = mav.MAV_COMP_ID_AUTOPILOT1  # 1

#: s between two updates of the download's progress line.
PROGRESS_PERIOD_S = 0.1

#: MAV_PARAM_TYPE values that hold floats.
FLOAT_TYPES = (mav.MAV_PARAM_TYPE_REAL32, mav.MAV_PARAM_TYPE_REAL64)


def type_name(ptype: int | None) -> str:
    if ptype is None:
        return "?"
    entry = mav.enums["MAV_PARAM_TYPE"].get(ptype)
    return entry.name.removeprefix("MAV_PARAM_TYPE_") if entry is not None else str(ptype)


def format_value(value: float, ptype: int | None) -> str:
    return f"{value:g}" if ptype in FLOAT_TYPES or ptype is None else str(int(value))


def parse_param_value(text: str, ptype: int | None) -> float:
    """Form text -> the value to send; ValueError for non-numbers, NaN/inf, and fractions for int types."""
    value = parse_number(text, "value")
    if ptype not in FLOAT_TYPES and ptype is not None and not value.is_integer():
        raise ValueError(f"value: {type_name(ptype)} takes a whole number, got {text.strip()!r}")
    return value


def matches(name: str, query: str) -> bool:
    """Case-insensitive substring search (``"law"`` finds ``CTL_LAW``)."""
    return query.strip().lower() in name.lower()


class ParamsScreen(Screen[None]):
    """Parameter list with search and edit; Escape (or ``p``) returns to the flight screen."""

    BINDINGS = [
        Binding("r", "reload", "Reload"),
        Binding("slash", "search", "Search", key_display="/"),
        Binding("w", "save_file", "Save"),
        Binding("o", "load_file", "Load"),
        Binding("D", "diff_file", "Diff"),
        Binding("escape,p", "back", "Back"),
    ]

    DEFAULT_CSS = """
    ParamsScreen #search {
        height: 1;
        border: none;
        padding: 0 1;
    }
    ParamsScreen #params {
        height: 1fr;
        border: round $primary;
    }
    ParamsScreen #details {
        height: 2;
        padding: 0 1;
        color: $text-muted;
    }
    ParamsScreen #message {
        height: 2;
        padding: 0 1;
    }
    """

    def __init__(self, session: Session) -> None:
        super().__init__()
        self.session = session
        self.values: dict[str, float] = {}
        self.component_of: dict[str, int] = {}  # name -> the component that owns it (1 autopilot, 25 HIL bridge)
        self.metadata: dict[int, dict[str, ParamMeta]] = {}  # component -> its parameters' metadata
        self.metadata_reason: dict[int, str] = {}  # component -> why it has none

    def compose(self) -> ComposeResult:
        yield Header()
        yield Input(placeholder="search (/): any part of a name, any case", id="search")
        yield DataTable(id="params", cursor_type="row", zebra_stripes=True)
        yield Static("", id="details", markup=False)
        yield Static("", id="message", markup=False)
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        self.sub_title = "params"
        table = self.query_one("#params", DataTable)
        table.add_columns("name", "value", "type", "comp", "unit", "range", "default")
        table.border_title = "Parameters (Enter: edit)"
        table.focus()
        self.action_reload()

    def say(self, text: str) -> None:
        self.query_one("#message", Static).update(text)

    def action_reload(self) -> None:
        v = self.session.vehicle
        if v is None:
            self.say("not connected")
            return
        self.say("loading parameters…")
        started_s = time.monotonic()
        loading: list[int | None] = [None]  # the component whose list is downloading (None: the autopilot)

        def show_progress() -> None:
            progress = v.param.list_progress(component=loading[0])
            if progress is not None:
                got, total = progress
                of = "" if loading[0] is None else f"component {loading[0]}'s "
                self.say(f"loading {of}parameters… {got} / {'?' if total is None else total}")

        ticker = self.set_interval(PROGRESS_PERIOD_S, show_progress)

        async def load() -> None:
            try:
                values = await v.get_all_params()
            except GcsError as exc:
                self.say(f"parameter list failed: {exc}")
                return
            owner = dict.fromkeys(values, AUTOPILOT_COMPID)
            note = ""
            wind = v.wind_component  # under HIL the simulator's bridge has the SIM_WIND_* parameters
            if wind is not None and wind != AUTOPILOT_COMPID:
                loading[0] = wind
                try:
                    more = await v.get_all_params(component=wind)
                except GcsError as exc:
                    note = f" (component {wind}'s list failed: {exc})"
                else:
                    for name, value in more.items():
                        if name not in values:  # the autopilot's wins a name both have
                            values[name], owner[name] = value, wind
                    note = f" ({len(more)} of component {wind})"
            elapsed_s = time.monotonic() - started_s
            self.session.law_available = LAW_PARAM in values and owner[LAW_PARAM] == AUTOPILOT_COMPID
            self.values, self.component_of = values, owner
            self.redraw()
            self.say(f"{len(self.values)} parameters{note}, downloaded in {elapsed_s:.1f} s")
            self.run_worker(self._load_metadata(sorted(set(owner.values()))), group="metadata", exclusive=True,
                            exit_on_error=False)

        async def load_then_stop() -> None:
            try:
                await load()
            finally:
                ticker.stop()

        self.run_worker(load_then_stop(), group="params", exclusive=True, exit_on_error=False)

    async def _load_metadata(self, components: list[int]) -> None:
        v = self.session.vehicle
        if v is None:
            return
        for comp in components:
            self.query_one("#details", Static).update(f"fetching component {comp}'s parameter metadata…")
            try:
                res = await v.metadata.parameters(component=comp)
            except GcsError as exc:
                self.metadata_reason[comp] = str(exc)
                continue
            if res.params is None:
                self.metadata_reason[comp] = res.reason
            else:
                self.metadata[comp] = res.params
        self.redraw()
        parts = [f"component {c}: {len(self.metadata[c])} described" if c in self.metadata
                 else f"component {c}: no metadata ({self.metadata_reason.get(c, '?')})" for c in components]
        self.query_one("#details", Static).update("metadata: " + "; ".join(parts))

    def meta(self, name: str) -> ParamMeta | None:
        """The metadata of a listed parameter, from its own component's file; None without one."""
        return self.metadata.get(self.component_of.get(name, AUTOPILOT_COMPID), {}).get(name)

    def redraw(self) -> None:
        table = self.query_one("#params", DataTable)
        v = self.session.vehicle
        query = self.query_one("#search", Input).value
        table.clear()
        for name in sorted(self.values):
            if matches(name, query):
                comp = self.component_of.get(name, AUTOPILOT_COMPID)
                ptype = v.param_type(name, component=comp) if v is not None else None
                meta, value = self.meta(name), self.values[name]
                text = pmv.value_text(value, ptype, meta) if meta is not None else format_value(value, ptype)
                if pmv.differs(value, ptype, meta):
                    text += " " + pmv.CHANGED
                table.add_row(name, text, type_name(ptype), str(comp), meta.units if meta else "",
                              pmv.range_text(meta), pmv.default_text(ptype, meta), key=name)

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        if event.row_key is None or event.row_key.value is None or not self.metadata:
            return
        name = str(event.row_key.value)
        comp = self.component_of.get(name, AUTOPILOT_COMPID)
        self.query_one("#details", Static).update(pmv.details(name, self.meta(name),
                                                              self.metadata_reason.get(comp, "")))

    def on_input_changed(self, event: Input.Changed) -> None:
        if event.input.id == "search":
            self.redraw()
            shown = self.query_one("#params", DataTable).row_count
            self.say(f"{shown} of {len(self.values)} parameters match {event.value!r}" if event.value
                     else f"{len(self.values)} parameters")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        if event.input.id == "search":
            self.query_one("#params", DataTable).focus()

    def action_search(self) -> None:
        self.query_one("#search", Input).focus()

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        event.stop()
        name = str(event.row_key.value)
        v = self.session.vehicle
        ptype = v.param_type(name, component=self.component_of.get(name)) if v is not None else None
        meta = self.meta(name)
        about = "".join(f", {x}" for x in (meta.units, pmv.range_text(meta)) if x) if meta is not None else ""

        def parse(texts: dict[str, str]) -> float:
            try:
                return pmv.parse_value(texts["value"], ptype, meta, name)
            except ValueError as exc:
                self.say(f"not sent: {exc}")
                raise

        form = FormScreen(f"{name} ({type_name(ptype)}{about})",
                          [Field("value", "value", format_value(self.values.get(name, 0.0), ptype))],
                          parse, buttons=[("set", "Set")])
        self.app.push_screen(form, lambda result: self._set(name, result))

    def _set(self, name: str, result: tuple[str, object] | None) -> None:
        v = self.session.vehicle
        if result is None:
            return
        if v is None:
            self.say("not connected")
            return
        value = float(result[1])  # type: ignore[arg-type]
        self.say(f"setting {name} = {value:g}…")

        async def set_it() -> None:
            try:
                await v.set_param(name, value, component=self.component_of.get(name))
            except GcsError as exc:
                self.say(f"FAILED: {exc}")
                return
            self.values[name] = value
            self.redraw()
            self.say(f"{name} = {value:g} (confirmed by the vehicle)")

        self.run_worker(set_it(), group="params", exclusive=True, exit_on_error=False)

    def action_save_file(self) -> None:
        file_dialogs.save_params(self)

    def action_load_file(self) -> None:
        file_dialogs.load_params_file(self)

    def action_diff_file(self) -> None:
        file_dialogs.diff_params_file(self)

    def action_back(self) -> None:
        """Escape: out of the search box first (back to the table, the filter kept), then off the screen."""
        search = self.query_one("#search", Input)
        if search.has_focus:
            self.query_one("#params", DataTable).focus()
            return
        self.app.pop_screen()
