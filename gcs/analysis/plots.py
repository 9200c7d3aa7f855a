"""PNG figures of one analysed flight (matplotlib, Agg backend; nothing is shown on screen).

* ``<prefix>_track_xy.png`` — the x–y (east–north) track against the objective, the 0.1 m band and the
  mission legs, with the hover window's part highlighted;
* ``<prefix>_position_attitude.png`` — e, n, u against the objective and roll, pitch, yaw (ENU/FLU, deg)
  against vehicle time, the hover window shaded;
* ``<prefix>_phase_plane.png`` — per channel the error phase plane (e, ė) from ``CTL`` over the window with
  the sliding line σ = c·e + ė = 0 (cf. the paper's Fig. 5B), when the log has a CTL array; a slope not in
  the log is named in the subplot's title and no line is drawn;
* ``<prefix>_attitude_setpoint.png`` and ``<prefix>_input_psd.png`` (``gcs.analysis.plots_law``): the attitude
  set-point against measured, and the PSD of U1..U4 per law segment, when the log has a CTL array.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gcs.analysis.controller import CHANNELS, window_rows
from gcs.analysis.load import Flight, attitude_enu
from gcs.analysis.report import FileReport
from link.profile import Ctl

_UNITS = {"x": "m", "y": "m", "z": "m", "roll": "rad", "pitch": "rad", "yaw": "rad"}


def _plt():  # noqa: ANN202 - pyplot module
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_track(flight: Flight, report: FileReport, path: Path) -> Path:
    """The x–y track (ENU m) against the objective; writes ``path``."""
    plt = _plt()
    h = report.hover
    p, t = flight.pos_enu_m, flight.pos_t_s
    inw = (t >= h.window_s[0]) & (t <= h.window_s[1])
    fig, ax = plt.subplots(figsize=(6.5, 6.0), dpi=110)
    ax.plot(p[:, 0], p[:, 1], color="0.7", lw=1.0, label="whole flight")
    ax.plot(p[inw, 0], p[inw, 1], color="tab:blue", lw=1.0, label="hover window")
    for leg in report.tracking:
        ax.plot([leg.from_enu_m[0], leg.to_enu_m[0]], [leg.from_enu_m[1], leg.to_enu_m[1]], "k--", lw=0.8)
        ax.plot(leg.to_enu_m[0], leg.to_enu_m[1], "ks", ms=5)
    oe, on = h.objective_enu_m[0], h.objective_enu_m[1]
    ax.add_patch(plt.Circle((oe, on), 0.1, fill=False, color="tab:red", ls=":", label="0.1 m"))
    ax.plot(oe, on, "x", color="tab:red", ms=10, mew=2, label=f"objective ({oe:g}, {on:g})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="east [m]", ylabel="north [m]",
           title=f"x–y track — rms_3d {h.rms_3d_m:.3f} m over {h.window_s[0]:.1f}–{h.window_s[1]:.1f} s")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_position_attitude(flight: Flight, report: FileReport, path: Path) -> Path:
    """e, n, u (m) and roll, pitch, yaw (deg, ENU/FLU) against vehicle time; writes ``path``."""
    plt = _plt()
    h = report.hover
    fig, axes = plt.subplots(3, 2, figsize=(11, 7.5), dpi=100, sharex=True)
    att = attitude_enu(flight)
    for i, name in enumerate(("east", "north", "up")):
        ax = axes[i, 0]
        ax.plot(flight.pos_t_s, flight.pos_enu_m[:, i], lw=0.9, color="tab:blue")
        ax.axhline(h.objective_enu_m[i], color="tab:red", ls="--", lw=0.9, label="objective")
        ax.set_ylabel(f"{name} [m]")
    for i, name in enumerate(("roll φ", "pitch θ", "yaw ψ")):
        ax = axes[i, 1]
        if att is not None:
            ax.plot(att[0], np.degrees(att[1][:, i]), lw=0.8, color="tab:green")
        else:
            ax.text(0.5, 0.5, "no ATTITUDE in the log", transform=ax.transAxes, ha="center")
        ax.set_ylabel(f"{name} [deg]")
    from gcs.analysis.plots_law import shade

    for ax in axes.flat:
        ax.axvspan(h.window_s[0], h.window_s[1], color="tab:orange", alpha=0.12, lw=0)
        shade(ax, report)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[2, 0].set_xlabel("vehicle time [s]")
    axes[2, 1].set_xlabel("vehicle time [s]")
    fig.suptitle(f"{Path(report.path).name}: position (ENU) and attitude — orange: hover window\ntop strips: law "
                 "segments (red ASTRL, blue TSTA, green CSMC, purple PID); dotted: mode changes; dashed: events",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _phase_axis(ax, ch: str, e: np.ndarray, edot: np.ndarray, c: float | None,  # noqa: ANN001
                source: str | None) -> None:
    from matplotlib.ticker import MaxNLocator

    ax.plot(e, edot, lw=0.5, color="tab:blue", alpha=0.8)
    if e.size:
        ax.plot(e[0], edot[0], "o", color="tab:green", ms=4, label="start")
        ax.plot(e[-1], edot[-1], "s", color="k", ms=4, label="end")
    unit = _UNITS[ch]
    if c is not None and e.size:
        lim = max(float(np.nanmax(np.abs(e))), 1e-6) * 1.1
        xs = np.array([-lim, lim])
        ax.plot(xs, -c * xs, "r--", lw=1.0, label="S = 0")
        ax.set_xlim(-lim, lim)
        span = float(np.nanmax(np.abs(edot))) * 1.2 + 1e-9
        ax.set_ylim(-span, span)
        where = {"params": "param", "ctl": "fit of CTL σ, e, ė"}.get(source or "", "?")
        ax.set_title(f"{ch}: S = {c:.3g}·e + ė = 0  (c: {where})", fontsize=9)
    else:
        ax.set_title(f"{ch}: sliding slope not in the log", fontsize=9)
    ax.axhline(0, color="0.6", lw=0.5)
    ax.axvline(0, color="0.6", lw=0.5)
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.ticklabel_format(axis="both", style="sci", scilimits=(-2, 3))
    ax.set_xlabel(f"e [{unit}]")
    ax.set_ylabel(f"ė [{unit}/s]")
    ax.grid(alpha=0.3)


def plot_phase_plane(flight: Flight, report: FileReport, path: Path) -> Path | None:
    """Phase planes (e, ė) per channel with the sliding line; None (nothing written) without CTL."""
    ctl = report.controller
    rows = window_rows(flight, (report.hover.window_s[0], report.hover.window_s[1])) if ctl else None
    if ctl is None or rows is None or rows[0].size == 0:
        return None
    plt = _plt()
    e, edot = rows[1][:, Ctl.E], rows[1][:, Ctl.EDOT]
    fig, axes = plt.subplots(2, 3, figsize=(12, 7.5), dpi=100)
    for i, (ax, ch) in enumerate(zip(axes.flat, CHANNELS, strict=True)):
        _phase_axis(ax, ch, e[:, i], edot[:, i], ctl.slopes.get(ch), ctl.slope_source.get(ch))
    axes[0, 0].legend(loc="best", fontsize=7)
    fig.suptitle(f"phase plane (e, ė) over {report.hover.window_s[0]:.1f}–{report.hover.window_s[1]:.1f} s, "
                 f"law {ctl.law or '?'} (cf. paper Fig. 5B)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_plots(flight: Flight, report: FileReport, out_dir: Path, *, prefix: str | None = None) -> list[Path]:
    """All figures of one file into ``out_dir``; returns the paths written."""
    stem = prefix or Path(report.path).stem
    out = [plot_track(flight, report, out_dir / f"{stem}_track_xy.png"),
           plot_position_attitude(flight, report, out_dir / f"{stem}_position_attitude.png")]
    from gcs.analysis.plots_law import plot_attitude_setpoint, plot_input_psd

    more = [plot_phase_plane(flight, report, out_dir / f"{stem}_phase_plane.png"),
            plot_attitude_setpoint(flight, report, out_dir / f"{stem}_attitude_setpoint.png"),
            plot_input_psd(flight, report, out_dir / f"{stem}_input_psd.png")]
    return out + [p for p in more if p is not None]
