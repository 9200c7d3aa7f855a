"""Progress of ``gcs experiment`` on stderr: which law and which phase is running.

On a terminal a live table (rich), one row per law: phase, vehicle time, distance to the objective, and the
outcome once done. Elsewhere (a pipe, a log file, a test) one line per phase change::

    gcs experiment: [astrl] takeoff  to 1 m
"""

from __future__ import annotations

import math
import sys
import time
from types import TracebackType
from typing import IO, Any

PREFIX = "gcs experiment"


class Progress:
    """Shows phases; use as a context manager (the live display is stopped on exit, Ctrl+C included)."""

    def __init__(self, laws: tuple[str, ...], stream: IO[str] | None = None, *,
                 live: bool | None = None) -> None:
        self.laws = laws
        self.stream = sys.stderr if stream is None else stream
        self.live_mode = self.stream.isatty() if live is None else live
        self._rows: dict[str, dict[str, Any]] = {law: {"phase": "waiting", "detail": "", "tel": None,
                                                       "since": None} for law in laws}
        self._live: Any = None

    def __enter__(self) -> Progress:
        if self.live_mode:
            from rich.console import Console
            from rich.live import Live

            self._live = Live(get_renderable=self._render, console=Console(file=self.stream),
                              refresh_per_second=4, transient=False)
            self._live.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._live is not None:
            self._live.stop()
            self._live = None

    # -- events -----------------------------------------------------------------------------------
    def phase(self, law: str, phase: str, detail: str = "") -> None:
        row = self._rows.setdefault(law, {"phase": "", "detail": "", "tel": None, "since": None})
        row.update(phase=phase, detail=detail, since=time.monotonic())
        if not self.live_mode:
            self._line(f"[{law}] {phase}" + (f"  {detail}" if detail else ""))

    def attach(self, law: str, telemetry: Any) -> None:
        self._rows[law]["tel"] = telemetry

    def done(self, result: Any) -> None:
        detail = "" if result.error is None else result.error
        self.phase(result.law, result.status, detail)

    def message(self, text: str) -> None:
        """A line outside the table (printed above the live display on a terminal)."""
        if self._live is not None:
            self._live.console.print(text, markup=False, highlight=False)
        else:
            self._line(text)

    def _line(self, text: str) -> None:
        self.stream.write(f"{PREFIX}: {text}\n")
        self.stream.flush()

    # -- live table -------------------------------------------------------------------------------
    def _render(self) -> Any:
        from rich.table import Table
        from rich.text import Text

        table = Table(title="Experiment I over MAVLink", title_justify="left", expand=False)
        for col in ("law", "phase", "vehicle t (s)", "|e| now (m)", "detail"):
            table.add_column(col, no_wrap=col != "detail")
        for law, row in self._rows.items():
            tel = row["tel"]
            t = "" if tel is None or tel.t_s is None else f"{tel.t_s:8.2f}"
            done = row["phase"] in ("ok", "failed", "interrupted")  # after landing |e| means nothing
            d = "" if done or tel is None or not math.isfinite(tel.distance_m) else f"{tel.distance_m:.3f}"
            style = {"ok": "green", "failed": "red", "interrupted": "yellow"}.get(row["phase"], "")
            phase = Text(row["phase"], style=style)
            if tel is not None and row["phase"] == "settle" and tel.inside_since is not None and tel.t_s:
                row_detail = f"inside for {tel.t_s - tel.inside_since:.1f} s"
            else:
                row_detail = row["detail"]
            table.add_row(Text(law), phase, t, d, Text(row_detail))
        return table
