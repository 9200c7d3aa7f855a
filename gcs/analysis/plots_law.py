"""The figures of ``gcs analyse --plot`` that follow the control law (matplotlib, Agg; README "gcs analyse").

* ``<prefix>_attitude_setpoint.png`` — roll, pitch, yaw set-points the controller computed (``CTL`` 34–36,
  ``link.profile.Ctl.ATT_D``: φ_d, θ_d, ψ_d, ENU/FLU rad) against the measured ATTITUDE (NED/FRD on the wire, turned
  into ENU/FLU by ``gcs.analysis.load.attitude_enu``), in degrees against vehicle time, with the error's RMS per law
  segment over the hover window; a timeline strip on top shows the modes (HEARTBEAT), the law segments, the hover
  window and the ``/gcs/events``.
* ``<prefix>_input_psd.png`` — the power spectral density of U1..U4 (``CTL`` 0–3) per law segment over its part
  of the hover window (``scipy.signal.welch``, Hann windows of 128 samples or the segment, half overlap, mean
  removed; N²/Hz for U1..U3, (N·m)²/Hz for U4): where the chattering index (total variation per second, the
  ``controller`` figure) says *how much* an input chatters, the PSD says at *which frequencies*. CTL arrives at
  50 Hz of vehicle time; a lost sample is bridged by linear interpolation onto the median period (the legend
  counts such gaps), so the spectrum reaches 25 Hz.

:func:`shade` draws the law segments, modes and events on any time axis (the position/attitude figure uses it).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from gcs.analysis.load import Flight, attitude_enu, ctl_columns
from gcs.analysis.report import FileReport
from link.law_style import law_style
from link.profile import Ctl

#: Welch segment length, samples (2.56 s at 50 Hz: 0.39 Hz resolution, five averages in an 8 s segment); a segment
#: needs MIN_PSD_SAMPLES.
PSD_NPERSEG = 128
MIN_PSD_SAMPLES = 32
INPUT_UNITS = ("N", "N", "N", "N·m")


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def shade(ax: Any, report: FileReport) -> None:
    """Law segments as a strip along the axis' top edge in their law's colour; mode changes dotted grey and events
    dashed, as lines (the axis' own shading, such as the hover window, stays readable)."""
    for seg in report.segments or ():
        ax.axvspan(seg.t_s[0], seg.t_s[1], ymin=0.955, ymax=1.0, color=law_style(seg.law).color, alpha=0.7, lw=0)
    for m in report.summary.modes[1:]:
        ax.axvline(m["t_s"], color="0.45", ls=":", lw=0.8)
    for e in report.summary.events:
        if e["kind"] != "command":  # every command has its own event: too many lines
            ax.axvline(e["t_s"], color="tab:brown", ls="--", lw=0.7, alpha=0.7)


def timeline(ax: Any, report: FileReport) -> None:
    """A strip: modes (top row), law segments (middle), the hover window (bottom), events as labelled ticks."""
    end = max([report.summary.duration_s] + [s.t_s[1] for s in report.segments or ()])
    modes = report.summary.modes
    for k, m in enumerate(modes):
        t1 = modes[k + 1]["t_s"] if k + 1 < len(modes) else end
        ax.barh(2, t1 - m["t_s"], left=m["t_s"], height=0.8, color="0.85" if k % 2 else "0.7", edgecolor="w")
        if t1 - m["t_s"] > 0.08 * end:  # a label only where it fits
            ax.text((m["t_s"] + t1) / 2, 2, m["mode"] + ("*" if m["armed"] else ""), ha="center", va="center",
                    fontsize=7, clip_on=True)
    for seg in report.segments or ():
        st = law_style(seg.law)
        ax.barh(1, seg.t_s[1] - seg.t_s[0], left=seg.t_s[0], height=0.8, color=st.color, alpha=0.55, edgecolor="w")
        ax.text((seg.t_s[0] + seg.t_s[1]) / 2, 1, st.label, ha="center", va="center", fontsize=7, clip_on=True)
    w = report.hover.window_s
    ax.barh(0, w[1] - w[0], left=w[0], height=0.8, color="tab:orange", alpha=0.5)
    ax.text((w[0] + w[1]) / 2, 0, f"hover window ({report.hover.window_source})", ha="center", va="center",
            fontsize=7, clip_on=True)
    for e in report.summary.events:
        if e["kind"] == "command":
            continue
        ax.axvline(e["t_s"], color="tab:brown", ls="--", lw=0.7)
        ax.text(e["t_s"], 2.55, e["kind"], rotation=0, fontsize=6, color="tab:brown", ha="left", va="bottom")
    ax.set_yticks([0, 1, 2], ["window", "law", "mode"], fontsize=7)
    ax.set_ylim(-0.5, 3.1)
    ax.set_xlim(0.0, end)
    ax.tick_params(axis="x", labelsize=7)


def _in_scored(t: np.ndarray, seg: Any, last: bool) -> np.ndarray:
    """The samples of ``t`` in a segment's scored part, as the segment's score selects them (start <= t < end, the
    window's end or the last segment's end included)."""
    a, b = seg.window_s
    return (t >= a) & ((t <= b) if (last or b < seg.t_s[1]) else (t < b))


def _wrap_deg(rad: np.ndarray) -> np.ndarray:
    return np.degrees(np.mod(rad + math.pi, 2 * math.pi) - math.pi)


def attitude_errors(flight: Flight, report: FileReport) -> list[tuple[str, list[float | None]]] | None:
    """Per law segment with a part in the hover window: (law, RMS of measured − set-point for roll, pitch, yaw,
    deg; yaw's difference wrapped to ±180), measured interpolated onto the CTL times. None without CTL or
    ATTITUDE."""
    ctl, att = ctl_columns(flight), attitude_enu(flight)
    if ctl is None or att is None or att[0].size < 2:
        return None
    order = np.argsort(att[0], kind="stable")
    ta, rpy = att[0][order], att[1][order]
    out: list[tuple[str, list[float | None]]] = []
    segs = report.segments or []
    for k, seg in enumerate(segs):
        if seg.window_s is None:
            continue
        sel = _in_scored(ctl[0], seg, k == len(segs) - 1)
        if not sel.any():
            out.append((seg.law, [None, None, None]))
            continue
        tc, want = ctl[0][sel], ctl[1][sel][:, Ctl.ATT_D]
        rms: list[float | None] = []
        for i in range(3):
            got = np.interp(tc, ta, np.unwrap(rpy[:, i]) if i == 2 else rpy[:, i])
            d = np.degrees(np.mod(got - want[:, i] + math.pi, 2 * math.pi) - math.pi)
            rms.append(float(np.sqrt(np.mean(d**2))))
        out.append((seg.law, rms))
    return out


def plot_attitude_setpoint(flight: Flight, report: FileReport, path: Path) -> Path | None:
    """Set-point (CTL 34–36) against measured attitude, with the timeline; None (nothing written) without CTL."""
    ctl = ctl_columns(flight)
    if ctl is None or ctl[0].size == 0:
        return None
    plt = _plt()
    att = attitude_enu(flight)
    fig, axes = plt.subplots(4, 1, figsize=(11, 8.5), dpi=100, sharex=True,
                             gridspec_kw={"height_ratios": [0.9, 2, 2, 2]})
    timeline(axes[0], report)
    errors = attitude_errors(flight, report) or []
    for i, name in enumerate(("roll φ", "pitch θ", "yaw ψ")):
        ax = axes[i + 1]
        shade(ax, report)
        if att is not None:
            ax.plot(att[0], _wrap_deg(att[1][:, i]), lw=0.9, color="tab:blue", label="measured (ATTITUDE)")
        else:
            ax.text(0.5, 0.5, "no ATTITUDE in the log", transform=ax.transAxes, ha="center")
        ax.plot(ctl[0], _wrap_deg(ctl[1][:, Ctl.ATT_D][:, i]), lw=0.9, color="k", ls="--",
                label="set-point (CTL 34–36)")
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(alpha=0.3)
        rms = ", ".join(f"{law_style(law).label} {v[i]:.2f}°" for law, v in errors if v[i] is not None)
        ax.set_title(f"{name}: RMS of measured − set-point over each law's part of the hover window: {rms or '-'}",
                     fontsize=8, loc="left")
    axes[1].legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("vehicle time [s]")
    fig.suptitle(f"{Path(report.path).name}: attitude set-point (CTL 34–36) against measured, ENU/FLU — top "
                 "strips: law segments; dotted: mode changes; dashed: events", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def uniform(t: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, float, int]:
    """(U on a uniform grid at the median period, that period s, gaps bridged: intervals > 1.5 periods)."""
    order = np.argsort(t, kind="stable")
    t, u = t[order], u[order]
    dt = float(np.median(np.diff(t)))
    grid = t[0] + dt * np.arange(int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
    gaps = int(np.count_nonzero(np.diff(t) > 1.5 * dt))
    return np.stack([np.interp(grid, t, u[:, i]) for i in range(u.shape[1])], axis=1), dt, gaps


def input_psd(flight: Flight, report: FileReport) -> list[dict[str, Any]]:
    """Per law segment with a part in the hover window: {law, window_s, f_hz, psd (F, 4), gaps, nperseg} or, when
    that part is too short, {law, window_s, too_short: samples}."""
    from scipy.signal import welch

    ctl = ctl_columns(flight)
    if ctl is None:
        return []
    out: list[dict[str, Any]] = []
    segs = report.segments or []
    for k, seg in enumerate(segs):
        if seg.window_s is None:
            continue
        sel = _in_scored(ctl[0], seg, k == len(segs) - 1)
        n = int(np.count_nonzero(sel))
        if n < MIN_PSD_SAMPLES:
            out.append({"law": seg.law, "window_s": seg.window_s, "too_short": n})
            continue
        u, dt, gaps = uniform(ctl[0][sel], ctl[1][sel][:, Ctl.U])
        nper = min(PSD_NPERSEG, u.shape[0])
        f, p = welch(u, fs=1.0 / dt, nperseg=nper, axis=0)
        out.append({"law": seg.law, "window_s": seg.window_s, "f_hz": f, "psd": p, "gaps": gaps, "nperseg": nper,
                    "chatter_index": seg.chatter_index})
    return out


def plot_input_psd(flight: Flight, report: FileReport, path: Path) -> Path | None:
    """PSD of U1..U4 per law segment; None (nothing written) without CTL in the hover window."""
    spectra = input_psd(flight, report)
    if not spectra:
        return None
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), dpi=100, sharex=True)
    for i, ax in enumerate(axes.flat):
        for s in spectra:
            st = law_style(s["law"])
            span = f"{s['window_s'][0]:.1f}–{s['window_s'][1]:.1f} s"
            if "too_short" in s:
                ax.plot([], [], color=st.color, label=f"{st.label} {span}: {s['too_short']} samples, too short")
                continue
            tv = "" if s["chatter_index"] is None else f", TV {s['chatter_index'][i]:.3g} {INPUT_UNITS[i]}/s"
            gaps = f", {s['gaps']} gap(s) bridged" if s["gaps"] else ""
            keep = s["f_hz"] > 0  # the mean is removed: f = 0 holds nothing to draw on a log axis
            ax.semilogy(s["f_hz"][keep], np.maximum(s["psd"][keep, i], 1e-30), color=st.color, ls=st.linestyle,
                        lw=st.linewidth, zorder=st.zorder, label=f"{st.label} {span}{tv}{gaps}")
        ax.set_title(f"U{i + 1}", fontsize=10)
        unit = INPUT_UNITS[i] if i < 3 else f"({INPUT_UNITS[i]})"
        ax.set_ylabel(f"PSD [{unit}²/Hz]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="upper right", fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("frequency [Hz]")
    fig.suptitle(f"{Path(report.path).name}: PSD of U1..U4 per law segment over the hover window (Welch, Hann "
                 f"{PSD_NPERSEG} samples, mean removed); TV: chattering index", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
