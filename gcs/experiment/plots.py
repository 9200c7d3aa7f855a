"""PNG figures of an experiment, in the style of the paper's Figures 12 and 13 (matplotlib, Agg).

* ``fig12_track_xy.png`` — the east–north track of every law: left the whole flight (take-off at home, the
  flight to the objective, the gust, the landing), right a zoom on the gust window around the objective
  with the 0.1 m circle and the wind direction;
* ``fig13_position_attitude.png`` — east, north, up against the objective and roll, pitch, yaw (ENU/FLU,
  deg) of every law against the time since the gust started, the gust span shaded;
* ``fig13_hover_error.png`` — the error per axis and |e| from 3 s before the gust to the land command,
  with the 0.1 m band, and the wind speed each vehicle reported (WIND_COV, same colours).

Times are vehicle time; each law's curves are aligned on its own gust start (the hover window's start,
found from WIND_COV exactly as ``gcs analyse`` finds it).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from gcs.analysis.load import attitude_enu, wind_columns
from gcs.experiment.runner import GUST_MARGIN_S
from link.law_style import line_kwargs

PAD_S = 3.0  # s shown before the gust in the hover-error figure


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _style(law: str, *, scale: float = 1.0, **extra: Any) -> dict[str, Any]:
    """The project's palette and line style of ``law`` (link/law_style.py), for ``Axes.plot``."""
    return line_kwargs(law, scale=scale) | extra


def _legend_below(fig: Any, axes: Any, **extra: Any) -> None:
    """One legend under the axes (outside them, so it hides no data): every axis's labels, each once."""
    handles, labels = [], []
    for ax in np.ravel(axes):
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 4), fontsize=8, frameon=False,
               **extra)


def _label(law: str, report: Any) -> str:
    return f"{law.upper()}  (rms_3d {report.hover.rms_3d_m:.3f} m)"


def _gust_arrow(ax: Any, from_deg: float) -> None:
    """An arrow in the top-left corner showing where the wind blows toward."""
    to = math.radians(from_deg + 180.0)  # bearing the air moves toward, clockwise from north
    dx, dy = math.sin(to), math.cos(to)
    x0, y0 = 0.1, 0.87
    ax.annotate("", xy=(x0 + 0.07 * dx, y0 + 0.07 * dy), xytext=(x0 - 0.07 * dx, y0 - 0.07 * dy),
                xycoords="axes fraction", arrowprops={"arrowstyle": "-|>", "color": "0.3", "lw": 1.5})
    ax.text(x0 + 0.1, y0, "wind", transform=ax.transAxes, va="center", fontsize=8, color="0.3")


def plot_track(scored: dict[str, tuple[Any, Any]], cfg: Any, path: Path) -> Path:
    plt = _plt()
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(13, 6.8), dpi=100, layout="constrained")
    oe, on = cfg.objective_enu_m[0], cfg.objective_enu_m[1]
    zoom = 0.15
    for law, (flight, report) in scored.items():
        p, t = flight.pos_enu_m, flight.pos_t_s
        w0, w1 = report.hover.window_s
        inw = (t >= w0) & (t <= w1)
        ax0.plot(p[:, 0], p[:, 1], **_style(law, label="_nolegend_"))
        ax1.plot(p[inw, 0], p[inw, 1], **_style(law, scale=0.8, label=_label(law, report)))
        if inw.any():
            zoom = max(zoom, float(np.nanmax(np.abs(p[inw, :2] - [oe, on]))) * 1.1)
    for ax in (ax0, ax1):
        ax.plot(oe, on, "x", color="k", ms=11, mew=2.2, label=f"objective ({oe:g}, {on:g})", zorder=5)
        ax.add_patch(plt.Circle((oe, on), 0.1, fill=False, color="k", ls=":", lw=1.0, label="0.1 m"))
        ax.set(xlabel="east x [m]", ylabel="north y [m]")
        ax.grid(alpha=0.3)
    ax0.plot(0, 0, "s", color="0.4", ms=6, label="home")
    ax0.set_aspect("equal", adjustable="datalim")
    ax0.set_title("whole flight: take-off, goto, gust, landing")
    ax1.set_xlim(oe - zoom, oe + zoom)
    ax1.set_ylim(on - zoom, on + zoom)
    ax1.set_aspect("equal")
    ax1.set_title(f"during the gust ({cfg.gust_min_m_s:g}–{cfg.gust_max_m_s:g} m/s "
                  f"from {cfg.gust_from_deg:g}°, {cfg.duration_s:g} s)")
    _gust_arrow(ax1, cfg.gust_from_deg)
    _legend_below(fig, (ax1, ax0))
    fig.suptitle("Experiment I over MAVLink — x–y track per law (cf. paper Fig. 12)")
    fig.savefig(path)
    plt.close(fig)
    return path


def _shade(ax: Any, duration_s: float) -> None:
    ax.axvspan(0.0, duration_s, color="tab:gray", alpha=0.13, lw=0)


def plot_position_attitude(scored: dict[str, tuple[Any, Any]], cfg: Any, path: Path) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(3, 2, figsize=(13, 9), dpi=100, sharex=True, layout="constrained")
    for i in (1, 2):
        axes[i, 1].sharey(axes[0, 1])  # roll and pitch (and yaw) on one scale: they are compared
    for law, (flight, report) in scored.items():
        g0 = report.hover.window_s[0]
        t = flight.pos_t_s - g0
        for i in range(3):
            axes[i, 0].plot(t, flight.pos_enu_m[:, i], **_style(law, scale=0.8, label=_label(law, report)))
        att = attitude_enu(flight)
        if att is not None:
            for i in range(3):
                axes[i, 1].plot(att[0] - g0, np.degrees(att[1][:, i]), **_style(law, scale=0.7, label="_nolegend_"))
    for i, name in enumerate(("east x", "north y", "up z")):
        axes[i, 0].axhline(cfg.objective_enu_m[i], color="k", ls="--", lw=1.0, label="objective")
        axes[i, 0].set_ylabel(f"{name} [m]")
    for i, name in enumerate(("roll φ", "pitch θ", "yaw ψ")):
        axes[i, 1].set_ylabel(f"{name} [deg]")
    for ax in axes.flat:
        _shade(ax, cfg.duration_s)
        ax.grid(alpha=0.3)
    import matplotlib.patches as mpatches

    axes[0, 0].add_patch(mpatches.Rectangle((0, 0), 0, 0, color="tab:gray", alpha=0.25, label="gust"))
    _legend_below(fig, axes)
    axes[2, 0].set_xlabel("time since the gust started [s] (vehicle time)")
    axes[2, 1].set_xlabel("time since the gust started [s] (vehicle time)")
    fig.suptitle("Experiment I over MAVLink — position and attitude per law (cf. paper Fig. 13); "
                 "shaded: gust")
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_hover_error(scored: dict[str, tuple[Any, Any]], cfg: Any, path: Path) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(5, 1, figsize=(11, 10.5), dpi=100, sharex=True, layout="constrained",
                             gridspec_kw={"height_ratios": [1, 1, 1, 1.3, 0.8]})
    for i in (1, 2):
        axes[i].sharey(axes[0])  # the three error axes on one scale
    obj = np.asarray(cfg.objective_enu_m)
    for law, (flight, report) in scored.items():
        g0 = report.hover.window_s[0]
        t = flight.pos_t_s - g0
        sel = (t >= -PAD_S) & (t <= cfg.duration_s + GUST_MARGIN_S)  # up to the land command
        e = flight.pos_enu_m[sel] - obj
        for i in range(3):
            axes[i].plot(t[sel], e[:, i], **_style(law, scale=0.7, label="_nolegend_"))
        axes[3].plot(t[sel], np.linalg.norm(e, axis=1), **_style(law, scale=0.8, label=_label(law, report)))
        wind = wind_columns(flight)
        if wind is not None:
            wt = wind[0] - g0
            ws = (wt >= -PAD_S) & (wt <= cfg.duration_s + GUST_MARGIN_S)
            axes[4].step(wt[ws], wind[1][ws], where="post", **_style(law, scale=0.6, label="_nolegend_"))
    for i, name in enumerate(("e_x (east)", "e_y (north)", "e_z (up)")):
        axes[i].axhline(0.0, color="k", lw=0.6)
        axes[i].set_ylabel(f"{name} [m]")
    axes[3].axhline(0.1, color="k", ls=":", lw=1.0, label="0.1 m")
    axes[3].set_ylabel("|e| [m]")
    axes[4].set_ylabel("wind [m/s]")
    axes[4].set_ylim(0.0, max(cfg.gust_max_m_s * 1.15, 1.0))
    for ax in axes:
        _shade(ax, cfg.duration_s)
        ax.grid(alpha=0.3)
    _legend_below(fig, axes)
    axes[4].set_xlabel("time since the gust started [s] (vehicle time)")
    fig.suptitle("Experiment I over MAVLink — hover error through the gust (shaded: the scored window)")
    fig.savefig(path)
    plt.close(fig)
    return path


def write_plots(scored: dict[str, tuple[Any, Any]], cfg: Any, out_dir: Path) -> list[Path]:
    """Every figure into ``out_dir`` (which exists); returns the paths written."""
    return [plot_track(scored, cfg, out_dir / "fig12_track_xy.png"),
            plot_position_attitude(scored, cfg, out_dir / "fig13_position_attitude.png"),
            plot_hover_error(scored, cfg, out_dir / "fig13_hover_error.png")]
