"""One modal form for every small input of the TUI (gust, objective, waypoint, parameter value).

``FormScreen(title, fields, parse, ...)`` shows one ``Input`` per field; Enter or the first button
parses the texts with ``parse`` (which raises ValueError with a one-line reason, shown in the form) and
dismisses with ``(button_id, value)``; Escape dismisses with None. A preset button fills the fields with
its values and submits them as the first button would, in one press.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Static


@dataclass(frozen=True)
class Field:
    """One input: ``key`` in the texts passed to ``parse``, its ``label`` and initial text."""

    key: str
    label: str
    initial: str = ""


class FormScreen(ModalScreen[tuple[str, Any] | None]):
    """A small modal form; see the module docstring."""

    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    DEFAULT_CSS = """
    FormScreen {
        align: center middle;
    }
    FormScreen > Vertical {
        width: 60;
        max-width: 100%;
        height: auto;
        max-height: 100%;
        border: thick $primary;
        background: $surface;
        padding: 0 1;
    }
    FormScreen .row {
        height: 1;
        margin-top: 1;
    }
    FormScreen .row Label {
        width: 24;
        padding-top: 0;
    }
    FormScreen .row Input {
        width: 1fr;
        height: 1;
        border: none;
        padding: 0 1;
    }
    FormScreen #error {
        color: $error;
        height: auto;
    }
    FormScreen #buttons {
        height: 1;
        margin-bottom: 1;
    }
    FormScreen Button {
        width: auto;
        min-width: 6;
        margin-right: 2;
    }
    """

    def __init__(self, title: str, fields: Sequence[Field], parse: Callable[[dict[str, str]], Any], *,
                 buttons: Sequence[tuple[str, str]] = (("ok", "OK"),),
                 presets: Mapping[str, Mapping[str, str]] | None = None) -> None:
        super().__init__()
        self.form_title = title
        self.fields = list(fields)
        self.parse = parse
        self.buttons = list(buttons)
        self.presets = dict(presets or {})

    def compose(self) -> ComposeResult:
        with Vertical() as box:
            box.border_title = self.form_title
            for f in self.fields:
                with Horizontal(classes="row"):
                    yield Label(f.label)
                    yield Input(f.initial, id=f"field-{f.key}")
            yield Static("", id="error", markup=False)
            with Horizontal(id="buttons"):
                for bid, label in self.buttons:
                    yield Button(label, id=f"button-{bid}", compact=True,
                                 variant="primary" if bid == self.buttons[0][0] else "default")
                for i, name in enumerate(self.presets):
                    yield Button(name, id=f"preset-{i}", compact=True, variant="warning")
                yield Button("Cancel", id="cancel", compact=True)

    def texts(self) -> dict[str, str]:
        return {f.key: self.query_one(f"#field-{f.key}", Input).value for f in self.fields}

    def submit(self, button_id: str) -> None:
        try:
            value = self.parse(self.texts())
        except ValueError as exc:
            self.query_one("#error", Static).update(str(exc))
            return
        self.dismiss((button_id, value))

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        self.submit(self.buttons[0][0])

    def on_button_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        bid = event.button.id or ""
        if bid == "cancel":
            self.dismiss(None)
        elif bid.startswith("preset-"):
            preset = list(self.presets.values())[int(bid.removeprefix("preset-"))]
            for key, text in preset.items():
                self.query_one(f"#field-{key}", Input).value = text
            self.submit(self.buttons[0][0])
        elif bid.startswith("button-"):
            self.submit(bid.removeprefix("button-"))

    def action_cancel(self) -> None:
        self.dismiss(None)
