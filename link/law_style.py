"""How every figure of the project draws each control law: one palette and line style, defined once.

The paper draws CSMC green dash-dot, TSTA blue dotted and ASTRL red solid; PID (our baseline, not in the
paper) gets a fourth style, purple dashed. Widths and drawing order are chosen so that no law hides another
where their curves coincide (TSTA and ASTRL often do): ASTRL's solid line lies lowest of the three paper
laws, TSTA's dotted line is drawn over it (wider, so the red shows between its dots), and CSMC, whose inputs
chatter into a solid band, lies under both.

It lives in ``link`` because that is the one package of ours that both ``sim_vehicle`` (the paper's figures,
the campaign plots) and ``gcs`` (the experiment's figures) may import (docs/architecture.md), next to the
law names of ``link.profile``. Pure data: no matplotlib here; ``line_kwargs`` returns keyword arguments for
``Axes.plot``.
"""

from __future__ import annotations

from dataclasses import dataclass

from link.profile import LAW_NAMES


@dataclass(frozen=True)
class LawStyle:
    """One law's look. color: a matplotlib colour; linestyle: a matplotlib line style; linewidth: points;
    zorder: drawing order (higher on top); label: the name in legends; marker: for scatter-like plots."""

    color: str
    linestyle: str
    linewidth: float
    zorder: float
    label: str
    marker: str


#: The project's palette, by law name (``link.profile.LAW_NAMES``).
LAW_STYLES: dict[str, LawStyle] = {
    "csmc": LawStyle(color="tab:green", linestyle="-.", linewidth=1.1, zorder=2.0, label="CSMC", marker="s"),
    "tsta": LawStyle(color="tab:blue", linestyle=":", linewidth=1.9, zorder=2.4, label="TSTA", marker="^"),
    "astrl": LawStyle(color="tab:red", linestyle="-", linewidth=1.2, zorder=2.2, label="ASTRL", marker="o"),
    "pid": LawStyle(color="tab:purple", linestyle="--", linewidth=1.1, zorder=2.1, label="PID", marker="D"),
}
#: Anything that is not a known law (a reference, an objective) is drawn in black by the callers.
UNKNOWN = LawStyle(color="0.3", linestyle="-", linewidth=1.0, zorder=1.5, label="?", marker="x")

assert set(LAW_STYLES) == set(LAW_NAMES), "every law of the profile needs a style"


def law_style(law: str) -> LawStyle:
    """The style of ``law`` (any case); a grey solid line labelled with the name for an unknown law."""
    style = LAW_STYLES.get(law.lower())
    if style is None:
        return LawStyle(UNKNOWN.color, UNKNOWN.linestyle, UNKNOWN.linewidth, UNKNOWN.zorder, law, UNKNOWN.marker)
    return style


def line_kwargs(law: str, *, scale: float = 1.0) -> dict[str, object]:
    """``Axes.plot`` keyword arguments for ``law``: color, linestyle, linewidth (times ``scale``), zorder, label.

    ``scale`` thins or thickens the line for dense panels, keeping the laws' relative widths."""
    s = law_style(law)
    return {"color": s.color, "linestyle": s.linestyle, "linewidth": s.linewidth * scale, "zorder": s.zorder,
            "label": s.label}
