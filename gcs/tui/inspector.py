"""The MAVLink inspector screen (``i`` on the flight screen; ``escape`` or ``i`` back): every message type seen
per component with its rate, count and last values; the fields of the one picked (Enter) with value and unit;
live plots of picked fields (Enter or space on a field) over the last ``w`` seconds, several at once.

It reads ``session.vehicle.inspector`` (``gcs.client.inspector``): on a ``ThreadedVehicle`` the snapshots the link
thread publishes, so redrawing never touches the link. The tables redraw at ``TABLE_HZ`` and the plot at
``PLOT_HZ``, both paced (``gcs.tui.pacing``: slower while redrawing is costly). The flight screen underneath
keeps its timers and its models fed while this one is shown.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.markup import escape
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header, Static
from textual_plotext import PlotextPlot

from gcs.client.inspector import MAX_SERIES, FieldKey, InspectorSnapshot, MessageKey, SeriesView
from gcs.tui.pacing import paced
from gcs.tui.session import Session

#: Hz of the tables' redraw.
TABLE_HZ = 4.0
#: Hz of the plot's redraw.
PLOT_HZ = 5.0
#: The plot's spans, s (``w`` cycles them).
SPANS_S = (30.0, 60.0, 10.0)
#: Colours of the series, in picking order.
COLOURS = ("cyan", "orange", "green", "magenta", "yellow", "red", "blue", "white")


class InspectorSource(Protocol):
    """What the screen reads: ``MessageInspector`` (a plain ``Vehicle``) or ``ThreadedInspector``."""

    def snapshot(self, *, detail: MessageKey | None = ..., span_s: float = ...,
                 summary_width: int = ...) -> InspectorSnapshot: ...

    def watch(self, key: FieldKey) -> bool: ...

    def unwatch(self, key: FieldKey) -> None: ...


def _mark(name: str, picked: set[str]) -> str:
    """A field's name, ``●`` before it when it is plotted."""
    return f"●{name}" if name in picked else f" {name}"


def rate_text(hz: float) -> str:
    return "∞" if math.isinf(hz) else f"{hz:.1f}" if hz < 100 else f"{hz:.0f}"


def value_text(value: float, enum: str | None = None) -> str:
    text = "NaN" if math.isnan(value) else f"{value:.0f}" if value.is_integer() and abs(value) < 1e15 \
        else f"{value:.6g}"
    return f"{text} {enum}" if enum else text


def series_label(s: SeriesView) -> str:
    """``1:1 ATTITUDE.roll rad``: what the legend shows of a series."""
    unit = f" {s.unit}" if s.unit else ""
    return f"{s.key.message.sysid}:{s.key.message.compid} {s.key.label}{unit}"


def plot_points(s: SeriesView, max_points: int) -> tuple[list[float], list[float]]:
    """The finite samples of ``s``, thinned to at most ``max_points`` (every k-th) for the terminal."""
    ok = np.isfinite(s.values) & np.isfinite(s.t_s)
    t, v = s.t_s[ok], s.values[ok]
    if t.size > max_points > 0:
        step = math.ceil(t.size / max_points)
        t, v = t[::-step][::-1], v[::-step][::-1]  # keep the newest sample
    return t.tolist(), v.tolist()


class InspectorScreen(Screen[None]):
    """The MAVLink inspector of the session's vehicle."""

    BINDINGS = [
        Binding("escape,i", "back", "Back", key_display="esc"),
        Binding("space", "toggle_plot", "Plot"),
        Binding("w", "span", "Window"),
        Binding("x", "clear_plots", "Clear"),
    ]

    DEFAULT_CSS = """
    InspectorScreen #messages {
        height: 1fr;
        min-height: 5;
        border: round $primary;
    }
    InspectorScreen #lower {
        height: 2fr;
        min-height: 12;
    }
    InspectorScreen #fields {
        width: 41;
        border: round $primary;
    }
    InspectorScreen #plotbox {
        width: 1fr;
        border: round $primary;
    }
    InspectorScreen #plot {
        height: 1fr;
    }
    InspectorScreen #legend {
        height: auto;
        max-height: 3;
    }
    InspectorScreen #info {
        height: 1;
        padding: 0 1;
    }
    """

    def __init__(self, session: Session) -> None:
        super().__init__()
        self.session = session
        self.detail: MessageKey | None = None
        self.span_s = SPANS_S[0]
        self._rows: list[str] = []  # the messages table's row keys, in order
        self._fields_of: MessageKey | None = None  # whose fields the fields table shows
        self._field_rows: list[str] = []
        self._colours: dict[FieldKey, str] = {}
        self.snap: InspectorSnapshot | None = None

    def compose(self) -> ComposeResult:
        yield Header()
        yield DataTable(id="messages", cursor_type="row", zebra_stripes=True)
        with Horizontal(id="lower"):
            yield DataTable(id="fields", cursor_type="row")
            with Vertical(id="plotbox"):
                yield PlotextPlot(id="plot")
                yield Static("", id="legend")
        yield Static("", id="info", markup=False)
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        messages = self.query_one("#messages", DataTable)
        messages.border_title = "Messages (Enter: fields)"
        for label, key in (("comp", "src"), ("message", "name"), ("Hz", "hz"), ("count", "count"),
                           ("last values", "values")):
            messages.add_column(label, key=key)
        self._field_columns()
        self.query_one("#plotbox", Vertical).border_title = f"Plot {self.span_s:g} s"
        self.table_pacer = paced(self, self.refresh_tables, TABLE_HZ)
        self.plot_pacer = paced(self, self.refresh_plot, PLOT_HZ)
        self.refresh_tables()
        messages.focus()

    def _field_columns(self) -> None:
        fields = self.query_one("#fields", DataTable)
        fields.clear(columns=True)
        fields.border_title = "Fields (Enter/space: plot)"
        for label, key, width in (("field", "field", 17), ("value", "value", 10), ("unit", "unit", 6)):
            fields.add_column(label, key=key, width=width)

    # ------------------------------------------------------------------ data

    @property
    def source(self) -> InspectorSource | None:
        v = self.session.vehicle
        return None if v is None else getattr(v, "inspector", None)

    def refresh_tables(self) -> None:
        """The table timer: a new snapshot, then the messages and fields tables updated in place."""
        src = self.source
        info = self.query_one("#info", Static)
        if src is None:
            info.update("not connected")
            return
        width = max(self.app.size.width - 40, 12)
        snap = self.snap = src.snapshot(detail=self.detail, span_s=self.span_s, summary_width=width)
        self._fill_messages(snap)
        if snap.detail == self.detail and self.detail is not None:
            self._fill_fields(snap)
        more = f" (+{snap.rows_left_out} not listed)" if snap.rows_left_out else ""
        refused = f"; {snap.refused_sources} sources refused (over 64)" if snap.refused_sources else ""
        comps = f"{snap.sources} component" + ("" if snap.sources == 1 else "s")
        info.update(f"{len(snap.rows)} messages{more} from {comps}{refused}; "
                    f"{len(snap.series)}/{MAX_SERIES} plotted")

    def _fill_messages(self, snap: InspectorSnapshot) -> None:
        table = self.query_one("#messages", DataTable)
        keys = [str(r.key) for r in snap.rows]
        if keys != self._rows:  # a new message type: rebuild in order, the cursor stays on its row
            current = self._rows[table.cursor_row] if 0 <= table.cursor_row < len(self._rows) else None
            table.clear()
            for r, k in zip(snap.rows, keys, strict=True):
                table.add_row(f"{r.key.sysid}:{r.key.compid}", Text(r.key.name), rate_text(r.rate_hz), str(r.count),
                              Text(r.summary), key=k)
            self._rows = keys
            if current in keys:
                table.move_cursor(row=keys.index(current), animate=False)
            return
        for r, k in zip(snap.rows, keys, strict=True):
            table.update_cell(k, "hz", rate_text(r.rate_hz))
            table.update_cell(k, "count", str(r.count))
            table.update_cell(k, "values", Text(r.summary))

    def _fill_fields(self, snap: InspectorSnapshot) -> None:
        table = self.query_one("#fields", DataTable)
        picked = {s.key.field for s in snap.series if s.key.message == snap.detail}
        names = [f.name for f in snap.fields]
        if snap.detail != self._fields_of or names != self._field_rows:
            self._field_columns()
            for f in snap.fields:
                table.add_row(_mark(f.name, picked), value_text(f.value, f.enum), f.unit, key=f.name)
            self._fields_of, self._field_rows = snap.detail, names
            table.border_title = escape(snap.detail.name) if snap.detail else "Fields"
            return
        for f in snap.fields:
            table.update_cell(f.name, "field", _mark(f.name, picked))
            table.update_cell(f.name, "value", value_text(f.value, f.enum))

    def refresh_plot(self) -> None:
        """The plot timer: every picked series over the last span, each labelled with its unit; a second
        unit on the right-hand axis."""
        plot = self.query_one("#plot", PlotextPlot)
        plt = plot.plt
        plt.clear_data()
        plt.clear_figure()
        self.query_one("#plotbox", Vertical).border_title = f"Plot {self.span_s:g} s"
        snap = self.snap
        series = snap.series if snap is not None else []
        plt.xlim(-self.span_s, 0.0)
        plt.xlabel("s")
        units = list(dict.fromkeys(s.unit for s in series))
        max_points = max(2 * plot.size.width, 10)
        for s in series:
            colour = self._colours.setdefault(s.key, COLOURS[len(self._colours) % len(COLOURS)])
            t, v = plot_points(s, max_points)
            if t:
                side = "left" if s.unit == units[0] else "right"
                plt.plot(t, v, marker="braille", color=colour, yside=side)
        if units:
            plt.ylabel(units[0] or "-", yside="left")  # type: ignore[call-arg]  # the stub says xside; plotext: yside
            if len(units) > 1:
                plt.ylabel(" ".join(u or "-" for u in units[1:]), yside="right")  # type: ignore[call-arg]
        legend = "  ".join(f"[{self._colours[s.key]}]━ {escape(series_label(s))}"
                           f"{' (right)' if len(units) > 1 and s.unit != units[0] else ''}[/]" for s in series)
        self.query_one("#legend", Static).update(legend or "pick a field: Enter on a message, then Enter or space"
                                                 " on a field")
        plot.refresh()

    # ------------------------------------------------------------------ keys and selections

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        if event.data_table.id == "messages":
            self._pick_message(event.cursor_row)
        elif event.data_table.id == "fields":
            self.action_toggle_plot()

    def _pick_message(self, row: int) -> None:
        snap = self.snap
        if snap is None or not 0 <= row < len(snap.rows):
            return
        self.detail = snap.rows[row].key
        self.refresh_tables()
        self.query_one("#fields", DataTable).focus()

    def action_toggle_plot(self) -> None:
        """Plot the field under the fields table's cursor, or stop plotting it."""
        table = self.query_one("#fields", DataTable)
        src, detail = self.source, self._fields_of
        if self.focused is not table:
            if self.focused is self.query_one("#messages", DataTable):
                self._pick_message(self.query_one("#messages", DataTable).cursor_row)
            return
        if src is None or detail is None or not 0 <= table.cursor_row < len(self._field_rows):
            return
        key = FieldKey(detail, self._field_rows[table.cursor_row])
        picked = self.snap is not None and any(s.key == key for s in self.snap.series)
        info = self.query_one("#info", Static)
        if picked:
            src.unwatch(key)
            self._colours.pop(key, None)
            info.update(f"stopped plotting {key.label}")
        elif src.watch(key):
            info.update(f"plotting {key.label}")
        else:
            info.update(f"{MAX_SERIES} fields are plotted already: x clears them, or pick one again to drop it")

    def action_span(self) -> None:
        """Cycle the plot's span through SPANS_S."""
        self.span_s = SPANS_S[(SPANS_S.index(self.span_s) + 1) % len(SPANS_S)]
        self.refresh_plot()

    def action_clear_plots(self) -> None:
        src = self.source
        if src is not None and self.snap is not None:
            for s in self.snap.series:
                src.unwatch(s.key)
        self._colours.clear()

    def action_back(self) -> None:
        self.app.pop_screen()
