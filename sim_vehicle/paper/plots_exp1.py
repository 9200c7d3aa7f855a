"""Experiment I's figures (emulated): Fig. 12 (the track in 3-D and in the x–y plane), Fig. 13 (position error
and attitude against time) and ``exp1_inputs.png`` (ours: the paper draws no input figure for Experiment I)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from link.law_style import law_style, line_kwargs
from sim_vehicle.paper.plots_sim2 import inputs_figure
from sim_vehicle.paper.plotting import angle_unit, figure, grid, in_degrees, legend_outside, line, save
from sim_vehicle.physics.wind import GustWind

if TYPE_CHECKING:
    from sim_vehicle.paper.reproduce import LawRun
    from sim_vehicle.paper.scenarios import Scenario


def _objective(scenario: Scenario) -> np.ndarray:
    return np.asarray(scenario.meta["objective_enu_m"], dtype=float)  # type: ignore[arg-type]


def _window(scenario: Scenario, runs: list[LawRun]) -> tuple[float, float]:
    """The hover score's window, as ``reproduce`` clips it to the run."""
    from sim_vehicle.paper.reproduce import metric_window

    return metric_window(runs[0].traj, scenario.h_s, *scenario.window_s)


def zoom_half_width_m(scenario: Scenario, runs: list[LawRun]) -> float:
    """Half-width of the x–y zoom on the objective: the median over the laws of each one's 95th percentile
    horizontal distance from the objective in the gust window (at least 0.15 m), so one law blown far away
    does not shrink the others to a dot; a law that leaves the zoom says so in the legend."""
    obj = _objective(scenario)
    t0, t1 = _window(scenario, runs)
    p95 = []
    for r in runs:
        sel = (r.traj.t_s >= t0) & (r.traj.t_s <= t1)
        d = np.hypot(r.traj.x[sel, 0] - obj[0], r.traj.x[sel, 1] - obj[1])
        p95.append(float(np.percentile(d, 95)) if d.size else 0.0)
    return max(0.15, 1.15 * float(np.median(p95)))


def fig12_track(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> Path:
    obj = _objective(scenario)
    t0, t1 = _window(scenario, runs)
    half = zoom_half_width_m(scenario, runs)
    fig = figure(figsize=(18, 6.8))
    left, right = fig.subfigures(1, 2, width_ratios=(1.0, 2.0))
    ax3 = left.add_subplot(projection="3d")
    ax_xy, ax_z = right.subplots(1, 2)
    for r in runs:
        x = r.traj.x
        ax3.plot(x[:, 0], x[:, 1], x[:, 2], **line_kwargs(r.law))
        line(ax_xy, x[:, 0], x[:, 1], r.law)
        sel = (r.traj.t_s >= t0) & (r.traj.t_s <= t1)
        d = np.hypot(x[sel, 0] - obj[0], x[sel, 1] - obj[1])
        out = float(np.mean(d > half)) if d.size else 0.0
        note = f" ({100 * out:.0f} % of the gust outside this view)" if out > 0.01 else ""
        line(ax_z, x[sel, 0], x[sel, 1], r.law, scale=0.75, label=f"{law_style(r.law).label}{note}")
    for ax in (ax_xy, ax_z):
        ax.plot(obj[0], obj[1], "x", color="k", ms=10, mew=2, zorder=6, label=f"objective {tuple(obj.tolist())}")
    ax3.scatter([obj[0]], [obj[1]], [obj[2]], marker="x", color="k", s=60)
    ax_z.add_patch(_circle((obj[0], obj[1]), 0.1))
    ax_z.set_xlim(obj[0] - half, obj[0] + half)
    ax_z.set_ylim(obj[1] - half, obj[1] + half)
    ax_z.set_aspect("equal")
    _wind_arrow(ax_z, scenario)
    ax3.set_xlabel("x east [m]")
    ax3.set_ylabel("y north [m]")
    ax3.set_zlabel("z up [m]")
    ax3.zaxis.labelpad = 2
    ax3.set_title("3-D track, the whole flight", fontsize=10)
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_title("x–y view, the whole flight", fontsize=10)
    ax_z.set_title(f"x–y view of the gust window {t0:g}–{t1:g} s around the objective", fontsize=10)
    for ax in (ax_xy, ax_z):
        ax.set_xlabel("x east [m]")
        ax.set_ylabel("y north [m]")
        ax.grid(alpha=0.3)
    legend_outside(fig, [ax_z], ncol=3)
    fig.suptitle("Fig. 12: Experiment I (emulated), the track from take-off at the origin")
    return save(fig, out_dir / "fig12_exp1_track.png")


def _circle(center: tuple[float, float], radius: float) -> object:
    from matplotlib.patches import Circle

    return Circle(center, radius, fill=False, color="k", ls=":", lw=1.0, label=f"{radius:g} m", zorder=5)


def _wind_arrow(ax: object, scenario: Scenario) -> None:
    """An arrow in the top-left corner of the zoom toward where the gust blows."""
    from_deg = next((w.from_deg for w in scenario.winds if isinstance(w, GustWind)), None)
    if from_deg is None:
        return
    to = math.radians(from_deg + 180.0)
    dx, dy = math.sin(to), math.cos(to)
    ax.annotate("", xy=(0.1 + 0.06 * dx, 0.88 + 0.06 * dy), xytext=(0.1 - 0.06 * dx, 0.88 - 0.06 * dy),  # type: ignore[attr-defined]
                xycoords="axes fraction", arrowprops={"arrowstyle": "-|>", "color": "0.3", "lw": 1.5})
    ax.text(0.17, 0.88, f"gust from {from_deg:g}°", transform=ax.transAxes, va="center", fontsize=8,  # type: ignore[attr-defined]
            color="0.3")


def fig13_position_attitude(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> Path:
    obj = _objective(scenario)
    t0, t1 = _window(scenario, runs)
    deg = in_degrees(runs)
    k_ang = 180.0 / np.pi if deg else 1.0
    fig = figure(figsize=(14, 9))
    axes = fig.subplots(4, 2, sharex=True)
    for k in range(1, 3):
        axes[k, 0].sharey(axes[0, 0])
        axes[k, 1].sharey(axes[0, 1])
    for r in runs:
        for k in range(3):
            line(axes[k, 0], r.traj.t_s, r.traj.x[:, k] - obj[k], r.law, scale=0.8)
            line(axes[k, 1], r.traj.t_s, r.traj.x[:, 3 + k] * k_ang, r.law, scale=0.8)
    for k, name in enumerate(("east", "north", "up")):
        axes[k, 0].set_ylabel(f"error {name} [m]")
        axes[k, 1].set_ylabel(f"{('roll φ', 'pitch θ', 'yaw ψ')[k]} [{angle_unit(deg)}]")
    w = runs[0].traj.wind_m_s
    axes[3, 0].plot(runs[0].traj.t_s, np.hypot(w[:, 0], w[:, 1]), color="tab:cyan", lw=0.8,
                    label="horizontal wind speed")
    axes[3, 0].set_ylabel("wind [m/s]")
    for r in runs:
        err = np.linalg.norm(r.traj.x[:, :3] - obj, axis=1)
        line(axes[3, 1], r.traj.t_s, err, r.law, scale=0.8)
    axes[3, 1].axhline(0.1, color="k", ls=":", lw=0.9, label="0.1 m")
    axes[3, 1].set_ylabel("|e| [m]")
    axes[3, 1].set_yscale("log")
    for ax in np.ravel(axes):
        ax.axvspan(t0, t1, color="0.5", alpha=0.08, lw=0)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].set_title("position error from the objective (shared scale)", fontsize=10)
    axes[0, 1].set_title("attitude (shared scale)", fontsize=10)
    grid(axes)
    legend_outside(fig, axes)
    fig.suptitle(f"Fig. 13: Experiment I (emulated), position and attitude; the gust window {t0:g}–{t1:g} s "
                 "is shaded")
    return save(fig, out_dir / "fig13_exp1_position_attitude.png")


def exp1_figures(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> list[Path]:
    return [fig12_track(scenario, runs, out_dir), fig13_position_attitude(scenario, runs, out_dir),
            inputs_figure(runs, "Experiment I (emulated): control inputs, ours: the paper draws none;",
                          out_dir / "exp1_inputs.png")]
