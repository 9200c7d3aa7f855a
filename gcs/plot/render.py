"""``gcs plot``'s two outputs: a terminal plot (plotext) and a PNG (matplotlib, Agg backend).

One panel per unit (series of the same unit share a y axis, labelled with it), sharing the time axis. The
vehicle's modes: PNG, shaded spans (a tint per mode) named above the first panel; terminal, a vertical line at
each change, named at the bottom of the first panel (its legend is at the top). Events: dashed lines with their
names (PNG), red lines (terminal). The terminal output also lists the mode changes and events with their times
below the plot.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gcs.plot.series import Mark, PlotData, Series, Span

#: panels at most (one per unit); series of further units join the last one.
MAX_PANELS = 4
_COLOURS = ("cyan", "orange", "green", "magenta", "blue", "red", "yellow", "gray")
_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_MARKERS = ("•", "+", "x", "*", "o", "#", "@", "%")


def by_unit(series: Sequence[Series]) -> list[tuple[str, list[Series]]]:
    """The series grouped by unit, in the order the units first appear; at most MAX_PANELS groups."""
    groups: dict[str, list[Series]] = {}
    for s in series:
        groups.setdefault(s.unit, []).append(s)
    items = list(groups.items())
    if len(items) > MAX_PANELS:
        rest = [s for _u, ss in items[MAX_PANELS - 1:] for s in ss]
        items = items[:MAX_PANELS - 1] + [(" / ".join(u or "-" for u, _ in items[MAX_PANELS - 1:]), rest)]
    return items


def _axis_label(unit: str) -> str:
    return unit if unit else "(no unit)"


def _finite(s: Series) -> tuple[np.ndarray, np.ndarray]:
    ok = np.isfinite(s.values)
    return s.t_s[ok], s.values[ok]


def listing(data: PlotData, limit: int = 40) -> list[str]:
    """The modes and events as text lines (``modes: 0.0 s AUTO.LOITER, …``), the first ``limit`` of each."""
    lines = []
    for what, items in (("modes", [f"{m.t0_s:.1f} s {m.label}" for m in data.modes]),
                        ("events", [f"{e.t_s:.1f} s {e.label}" for e in data.events])):
        if items:
            more = f", … ({len(items) - limit} more)" if len(items) > limit else ""
            lines.append(f"{what}: " + ", ".join(items[:limit]) + more)
    return lines


def terminal(data: PlotData, width: int, height: int, colour: bool) -> str:
    """The plot as text, ``width`` × ``height`` characters (ANSI colours when ``colour``)."""
    from plotext._figure import _figure_class  # type: ignore[import-untyped]  # a figure of its own per call

    groups = by_unit(data.series)
    fig = _figure_class()
    fig._limit_size(False, False)  # plotext clips a figure to the terminal's size by default: take the size asked
    fig.subplots(len(groups), 1)
    fig.plot_size(width, height)
    for row, (unit, series) in enumerate(groups, start=1):
        sub = fig.subplot(row, 1)
        sub.theme("pro" if colour else "clear")
        lo, hi = math.inf, -math.inf
        for k, s in enumerate(series):
            t, v = _finite(s)
            if t.size:
                lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
                sub.plot(t.tolist(), v.tolist(), label=f"{s.label} {unit}".strip(),
                         marker="braille" if colour else _MARKERS[k % len(_MARKERS)],
                         color=_COLOURS[k % len(_COLOURS)] if colour else None)
        sub.ylabel(_axis_label(unit))
        if math.isfinite(lo):
            ticks = [lo] if hi == lo else np.linspace(lo, hi, 4).tolist()
            sub.yticks(ticks, [f"{v:.4g}" for v in ticks])  # short labels, however large the values
        if row == len(groups):
            sub.xlabel("t s")
        _terminal_marks(sub, data.modes, data.events, (lo, hi), names=row == 1, colour=colour)
    out: str = fig.build()
    return out if colour else _ANSI.sub("", out)


def _terminal_marks(plt: Any, modes: list[Span], events: list[Mark], ylim: tuple[float, float], *,
                    names: bool, colour: bool) -> None:
    lo, _hi = ylim
    if not math.isfinite(lo):
        return
    modes = _readable(modes)
    for m in modes[1:]:
        plt.vline(m.t0_s, "gray" if colour else None)
    for e in events:
        plt.vline(e.t_s, "red" if colour else None)
    if names:
        for m in modes:
            plt.text(m.label, m.t0_s, lo, color="gray" if colour else None, alignment="left")  # from t0 on


def png(data: PlotData, path: Path, title: str) -> Path:
    """The plot as a PNG at ``path`` (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as mplt

    groups = by_unit(data.series)
    fig, axes = mplt.subplots(len(groups), 1, sharex=True, figsize=(11, 2.2 + 2.3 * len(groups)), squeeze=False)
    try:
        for ax, (unit, series) in zip(axes[:, 0], groups, strict=True):
            for s in series:
                ax.plot(s.t_s, s.values, lw=1.0, label=f"{s.label} ({unit})" if unit else s.label)
            ax.set_ylabel(_axis_label(unit))
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize=8)
            _png_marks(ax, data.modes, data.events)
        _png_names(axes[0, 0], data.modes, data.events)
        axes[-1, 0].set_xlabel("t s (receive time since the first message read)")
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    finally:
        mplt.close(fig)
    return path


#: names drawn at most (modes: beyond it only the long spans; events: the first ones).
MAX_NAMED = 30
_TINTS = ("#dbe9f6", "#f6e7d6", "#dff2df", "#efe0f3", "#f3f1d2", "#e4e4e4")


def _readable(modes: list[Span]) -> list[Span]:
    """All the spans, or in a storm of changes (more than MAX_NAMED: a flood of forged HEARTBEATs) only those
    longer than 1/MAX_NAMED of the whole, so that what is drawn stays readable (the listing has them all)."""
    if len(modes) <= MAX_NAMED:
        return modes
    total = modes[-1].t1_s - modes[0].t0_s
    return [m for m in modes if m.t1_s - m.t0_s >= total / MAX_NAMED]


def _png_marks(ax: object, modes: list[Span], events: list[Mark]) -> None:
    tints: dict[str, str] = {}
    for m in modes:
        tint = tints.setdefault(m.label, _TINTS[len(tints) % len(_TINTS)])
        ax.axvspan(m.t0_s, m.t1_s, color=tint, alpha=0.6, lw=0, zorder=0)  # type: ignore[attr-defined]
    for e in events:
        ax.axvline(e.t_s, color="0.35", ls="--", lw=0.8, zorder=1)  # type: ignore[attr-defined]


def _png_names(ax: object, modes: list[Span], events: list[Mark]) -> None:
    """Mode names above the first panel (at each span's start), event names along their lines."""
    trans = ax.get_xaxis_transform()  # type: ignore[attr-defined]
    for m in _readable(modes):
        ax.text(m.t0_s, 1.02, m.label, transform=trans, fontsize=7, rotation=20,  # type: ignore[attr-defined]
                ha="left", va="bottom", clip_on=False)
    for e in events[:MAX_NAMED]:
        ax.text(e.t_s, 0.97, e.label, transform=trans, fontsize=6, rotation=90,  # type: ignore[attr-defined]
                ha="right", va="top", color="0.25")
