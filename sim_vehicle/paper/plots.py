"""PNG figures of ``sim-vehicle reproduce --plot DIR``, numbered as the paper numbers them (README "Figures").

* sim1: ``fig3_adaptive_gain.png`` (L(σ) and the gain k/L(σ) for several α, β), ``fig4_sim1_roll.png``
  (A roll φ, B roll error, and the surface σ4), ``fig5_sim1_input.png`` (A U2 per law, B the roll phase plane
  with the sliding line);
* sim2 (``plots_sim2``): ``fig7_sim2_noise.png``, ``fig8_sim2_wind.png``, ``fig9_sim2_tracking.png``,
  ``fig10_sim2_inputs.png`` and ``sim2_chatter.png`` (ours: total variation per input per law);
* exp1 (``plots_exp1``): ``fig12_exp1_track.png`` (3-D and x–y), ``fig13_exp1_position_attitude.png`` and
  ``exp1_inputs.png`` (ours: the paper has no Experiment I input figure).

Paper figures not listed have nothing a simulation can draw (Figs. 1, 2, 6 and 11 are diagrams and photos).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from controllers.smc import adaptive_gain
from link.law_style import law_style
from sim_vehicle.paper import plots_exp1, plots_sim2
from sim_vehicle.paper.plotting import (
    REFERENCE,
    angle_unit,
    attitude_scale,
    figure,
    grid,
    has_surface,
    in_degrees,
    legend_outside,
    line,
    rate_unit,
    save,
)

if TYPE_CHECKING:
    from sim_vehicle.paper.reproduce import LawRun
    from sim_vehicle.paper.scenarios import Scenario

#: Fig. 3: (α, β) pairs drawn with β fixed at Table 2's 0.9, and with α fixed at Table 2's 0.5.
FIG3_ALPHAS = (0.1, 0.3, 0.5, 0.7, 0.9)
FIG3_BETAS = (0.3, 0.5, 0.9, 1.5, 3.0)
FIG3_GAIN = 10.0  # the nominal gain K of the paper's Fig. 3 (its text: the gain exceeds K = 10 once σ ≠ 0)
FIG3_SIGMA = np.linspace(-10.0, 10.0, 801)
LATE_S = 0.5  # Fig. 5A's last panel: the end of the run, step by step


def adaptive_gain_curve(sigma: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """L(σ) of Eq. 13-14 at each σ, from ``controllers.smc.adaptive_gain`` itself (L_min = α, the default)."""
    return np.array([adaptive_gain(float(s), alpha, beta, alpha) for s in sigma])


def fig3_adaptive_gain(out_dir: Path) -> Path:
    fig = figure(figsize=(11, 7))
    axes = fig.subplots(2, 2, sharex=True, sharey="row")
    colors = ("tab:purple", "tab:blue", "tab:red", "tab:orange", "tab:brown")
    for col, (vary, values) in enumerate((("α", FIG3_ALPHAS), ("β", FIG3_BETAS))):
        for v, color in zip(values, colors, strict=True):
            alpha, beta = (v, 0.9) if vary == "α" else (0.5, v)
            lv = adaptive_gain_curve(FIG3_SIGMA, alpha, beta)
            label = f"α = {alpha:g}, β = {beta:g}"
            axes[0, col].plot(FIG3_SIGMA, lv, color=color, lw=1.3, label=label)
            axes[1, col].plot(FIG3_SIGMA, FIG3_GAIN / lv, color=color, lw=1.3, label=label)
        fixed = "β = 0.9" if vary == "α" else "α = 0.5"
        axes[0, col].set_title(f"L(σ) for several {vary} ({fixed})", fontsize=10)
        axes[1, col].set_title(f"gain K/L(σ), K = {FIG3_GAIN:g}", fontsize=10)
        axes[0, col].legend(fontsize=8, loc="lower center")
        axes[1, col].set_xlabel("σ")
    axes[0, 0].set_ylabel("L(σ)")
    axes[1, 0].set_ylabel("K / L(σ)")
    axes[0, 0].set_ylim(0.0, 1.05)
    grid(axes)
    fig.suptitle("Fig. 3: the adaptive factor L(σ) = max(α, α + (1 − α)·exp(−|σ|^β)) and the gain it gives")
    return save(fig, out_dir / "fig3_adaptive_gain.png")


def phase_plane(run: LawRun, degrees: bool) -> tuple[np.ndarray, np.ndarray, float]:
    """The roll channel's (e, ė) in the figure's units and its sliding slope c: the line σ = 0 is ė = −c·e."""
    k = attitude_scale(run, degrees)
    return run.traj.e[:, 3] * k, run.traj.e_dot[:, 3] * k, float(run.params.c[3])


def fig4_roll(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> Path:
    t_step, amp_deg = float(scenario.meta["t_step_s"]), float(scenario.meta["step_deg"])  # type: ignore[arg-type]
    deg = in_degrees(runs)
    au, ru = angle_unit(deg), rate_unit(deg)
    fig = figure(figsize=(10, 9))
    a1, a2, a3 = fig.subplots(3, 1, sharex=True)
    t = runs[0].traj.t_s
    to_unit = 1.0 if deg else np.pi / 180.0
    a1.plot(t, np.where(t >= t_step - 1e-9, amp_deg, 0.0) * to_unit, label="reference φ_d", **REFERENCE)
    for r in runs:
        phi = np.degrees(r.traj.x[:, 3]) * to_unit
        line(a1, r.traj.t_s, phi, r.law)
        line(a2, r.traj.t_s, r.traj.e[:, 3] * attitude_scale(r, deg), r.law)
        if has_surface(r):
            line(a3, r.traj.t_s, r.traj.sigma[:, 3] * attitude_scale(r, deg), r.law)
    a1.set_ylabel(f"(A) roll φ [{au}]")
    a2.set_ylabel(f"(B) roll error e = φ − φ_d [{au}]")
    a3.set_ylabel(f"sliding surface σ4 [{ru}]")
    a3.set_xlabel("time [s]")
    if t[-1] > t_step:
        a3.set_xlim(max(0.0, t_step - 1.0), min(float(t[-1]), t_step + 6.0))  # the response; later nothing moves
    for ax in (a2, a3):
        ax.axhline(0.0, color="k", lw=0.6, zorder=1)
    grid((a1, a2, a3))
    frame = "degree mode" if deg else "SI units, radians"
    fig.suptitle(f"Fig. 4: Simulation I, roll step response ({frame}; σ4 is ours, not in the paper's Fig. 4; "
                 f"the run lasts {float(t[-1]) + scenario.h_s:g} s)")
    legend_outside(fig, a1)
    return save(fig, out_dir / "fig4_sim1_roll.png")


def fig5_input_phase(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> Path:
    t_step = float(scenario.meta["t_step_s"])  # type: ignore[arg-type]
    deg = in_degrees(runs)
    fig = figure(figsize=(13, 2.3 * (len(runs) + 1) + 1.0))
    sub = fig.subfigures(1, 2, width_ratios=(1.35, 1.0))
    n = len(runs)
    axes = [sub[0].add_subplot(n + 1, 1, 1)]
    axes += [sub[0].add_subplot(n + 1, 1, i + 1, sharex=axes[0], sharey=axes[0]) for i in range(1, n)]
    for ax, r in zip(axes, runs, strict=True):
        line(ax, r.traj.t_s, r.traj.u[:, 1], r.law, scale=0.8)
        ax.set_ylabel(f"{law_style(r.law).label}\nU2 [N]")
    axes[-1].set_xlabel("time [s]")
    late = sub[0].add_subplot(n + 1, 1, n + 1)  # its own time axis: the end of the run, step by step
    t_end = float(runs[0].traj.t_s[-1])
    for r in runs:  # the chattering after settling, on a scale of its own
        sel = r.traj.t_s >= t_end - LATE_S
        line(late, r.traj.t_s[sel], r.traj.u[sel, 1], r.law, scale=0.8, marker=".", ms=3)
    late.set_ylabel(f"U2 [N], last\n{LATE_S:g} s (own scale)")
    late.set_xlabel("time [s]")
    grid([*axes, late])
    sub[0].suptitle(f"(A) roll input U2 per law (shared y scale); below, every law's last {LATE_S:g} s",
                    fontsize=10)
    ax = sub[1].subplots()
    slopes = set()
    for r in runs:
        e, edot, c = phase_plane(r, deg)
        after = r.traj.t_s >= t_step - 1e-9
        line(ax, e[after], edot[after], r.law)
        if after.any():
            ax.plot(e[after][0], edot[after][0], "o", color="k", ms=4, zorder=5)
        slopes.add(c)
    xlim = ax.get_xlim()
    xs = np.array([float(xlim[0]), float(xlim[1])])
    for c in sorted(slopes):
        ax.plot(xs, -c * xs, color="k", ls="--", lw=1.0, zorder=1, label=f"sliding line σ = 0: ė = −{c:g}·e")
    ax.set_xlim(xlim)
    ax.plot([], [], "o", color="k", ms=4, label="at the step")
    ax.set_xlabel(f"roll error e [{angle_unit(deg)}]")
    ax.set_ylabel(f"roll error rate ė [{rate_unit(deg)}]")
    ax.grid(alpha=0.3)
    sub[1].suptitle("(B) phase plane of the roll channel", fontsize=10)
    legend_outside(fig, [*axes, ax])
    fig.suptitle("Fig. 5: Simulation I, roll input and phase plane (from the step)")
    return save(fig, out_dir / "fig5_sim1_input.png")


def sim1_figures(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> list[Path]:
    return [fig3_adaptive_gain(out_dir), fig4_roll(scenario, runs, out_dir), fig5_input_phase(scenario, runs, out_dir)]


FIGURES: dict[str, Callable[[Scenario, list[LawRun], Path], list[Path]]] = {
    "sim1": sim1_figures, "sim2": plots_sim2.sim2_figures, "exp1": plots_exp1.exp1_figures,
}
