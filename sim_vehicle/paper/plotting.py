"""What every figure of ``reproduce --plot`` shares: matplotlib (Agg), the laws' palette, legends outside the
data, and the units of the data's frame.

The palette is the project's one (``link.law_style``). Units: a law's attitude errors, surfaces and rates are
logged in degrees when its gains are in degree mode (``ControlParams.degrees``: Simulation I's paper preset,
docs/paper.md §5) and in SI (rad, rad/s) otherwise; a figure shows them in degrees only when every law it
draws is in degree mode, and converts the others (σ = c·e + ė scales with the unit).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from controllers.params import FIELD_LAWS
from link.law_style import line_kwargs

if TYPE_CHECKING:
    from sim_vehicle.paper.reproduce import LawRun

INPUT_LABELS = ("U1 [N]", "U2 [N]", "U3 [N]", "U4 [N·m]")
REFERENCE = {"color": "k", "linestyle": "--", "linewidth": 0.9, "zorder": 1.0}


def plt() -> Any:
    """matplotlib's pyplot on the Agg backend (imported on first use: the CLI pays for it only with --plot)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot

    return pyplot


def figure(*, figsize: tuple[float, float]) -> Any:
    """A figure with constrained layout (room is kept for a legend placed outside the axes)."""
    return plt().figure(figsize=figsize, layout="constrained")


def save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt().close(fig)
    return path


def line(ax: Any, t: np.ndarray, y: np.ndarray, law: str, *, scale: float = 1.0, **extra: Any) -> None:
    """One law's curve in the project's style."""
    ax.plot(t, y, **(line_kwargs(law, scale=scale) | extra))


def legend_outside(fig: Any, axes: Any, *, ncol: int | None = None) -> None:
    """One legend for the figure, outside the axes (below them, under the x labels), so that it covers no
    data: the handles of every axis, each label once."""
    handles, labels, seen = [], [], set()
    for ax in np.ravel(axes):
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in seen and not lab.startswith("_"):
                seen.add(lab)
                handles.append(h)
                labels.append(lab)
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=ncol or min(len(labels), 6), fontsize=9,
                   frameon=False)


def logs_degrees(run: LawRun) -> bool:
    """Whether ``run`` logs its attitude errors, surfaces and rates in degrees: its gains are in degree mode
    and its law reads that flag (the sliding-mode laws; PID always works in SI)."""
    return bool(run.params.degrees) and run.law in FIELD_LAWS["degrees"]


def has_surface(run: LawRun) -> bool:
    """Whether ``run``'s law has a sliding surface σ (PID logs σ = 0)."""
    return run.law in FIELD_LAWS["c"]


def in_degrees(runs: list[LawRun]) -> bool:
    """True when every run logs its attitude channels in degrees (degree mode)."""
    return bool(runs) and all(logs_degrees(r) for r in runs)


def attitude_scale(run: LawRun, degrees: bool) -> float:
    """Factor turning ``run``'s logged attitude errors, surfaces and rates into degrees (``degrees``) or SI."""
    if logs_degrees(run) == degrees:
        return 1.0
    return 180.0 / math.pi if degrees else math.pi / 180.0


def angle_unit(degrees: bool) -> str:
    return "deg" if degrees else "rad"


def rate_unit(degrees: bool) -> str:
    return "deg/s" if degrees else "rad/s"


def grid(axes: Any) -> None:
    for ax in np.ravel(axes):
        ax.grid(alpha=0.3)
