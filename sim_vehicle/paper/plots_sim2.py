"""Simulation II's figures: Fig. 7 (sensor noise), Fig. 8 (wind), Fig. 9 (path, position, error, attitude),
Fig. 10 (inputs) and ``sim2_chatter.png`` (ours: the chattering index per input per law, README "Figures")."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from link.law_style import law_style
from sim_vehicle.paper.plotting import (
    INPUT_LABELS,
    REFERENCE,
    angle_unit,
    figure,
    grid,
    in_degrees,
    legend_outside,
    line,
    rate_unit,
    save,
)
from sim_vehicle.paper.simulate import disturbances

if TYPE_CHECKING:
    from sim_vehicle.paper.reproduce import LawRun
    from sim_vehicle.paper.scenarios import Scenario

#: The super-twisting laws, whose chattering the paper says is lower than CSMC's in every input.
STA_LAWS = ("tsta", "astrl")


def chatter_table(scenario: Scenario, runs: list[LawRun]) -> dict[str, list[float]]:
    """Per law, ``reproduce``'s ``chatter_index`` (total variation per second of U1..U4 over the metric
    window; N/s, N/s, N/s, N·m/s): the very numbers of the JSON."""
    from sim_vehicle.paper.reproduce import sim2_metrics

    return {r.law: sim2_metrics(scenario, r.traj)["chatter_index"] for r in runs}


def chatter_reversals(table: dict[str, list[float]]) -> list[tuple[int, str]]:
    """(input index 0..3, law) wherever a super-twisting law chatters at least as much as CSMC, i.e. where the
    paper's claim "TSTA and ASTRL reduce chattering in all inputs" does not hold. Empty without CSMC."""
    if "csmc" not in table:
        return []
    return [(i, law) for i in range(4) for law in STA_LAWS
            if law in table and table[law][i] >= table["csmc"][i]]


def fig7_noise(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> Path:
    noise, _ = disturbances(scenario, runs[0].seed, runs[0].traj.t_s.size)
    deg = in_degrees(runs)
    k_ang = 180.0 / np.pi if deg else 1.0
    t = runs[0].traj.t_s
    rows = (("position", (0, 1, 2), "m", 1.0), ("angle", (3, 4, 5), angle_unit(deg), k_ang),
            ("velocity", (6, 7, 8), "m/s", 1.0), ("rate", (9, 10, 11), rate_unit(deg), k_ang))
    names = (("x", "y", "z"), ("φ", "θ", "ψ"), ("ẋ", "ẏ", "ż"), ("φ̇", "θ̇", "ψ̇"))
    fig = figure(figsize=(13, 9))
    axes = fig.subplots(4, 3, sharex=True, sharey="row")
    for i, ((_, cols, unit, k), nm) in enumerate(zip(rows, names, strict=True)):
        for j, c in enumerate(cols):
            axes[i, j].plot(t, noise[:, c] * k, color="0.35", lw=0.3)
            axes[i, j].set_title(f"noise on {nm[j]} [{unit}]  (std {np.std(noise[:, c]) * k:.3g})", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    grid(axes)
    fig.suptitle(f"Fig. 7: Simulation II, sensor noise added to the measured state (seed {runs[0].seed}; the same "
                 "draws for every law)")
    return save(fig, out_dir / "fig7_sim2_noise.png")


def fig8_wind(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> Path:
    _, wind = disturbances(scenario, runs[0].seed, runs[0].traj.t_s.size)
    t = runs[0].traj.t_s
    fig = figure(figsize=(11, 7))
    axes = fig.subplots(3, 1, sharex=True, sharey=True)
    bounds = getattr(scenario.winds[0], "bound_m_s", None) if scenario.winds else None
    for k, (ax, name) in enumerate(zip(axes, ("x (east)", "y (north)", "z (up)"), strict=True)):
        ax.plot(t, wind[:, k], color="tab:cyan", lw=0.4, label="wind velocity")
        if bounds is not None:
            ax.axhline(bounds[k], color="k", ls=":", lw=0.9, label="± bound (σ = bound/3, clipped)")
            ax.axhline(-bounds[k], color="k", ls=":", lw=0.9)
        ax.set_ylabel(f"wind {name} [m/s]")
    axes[-1].set_xlabel("time [s]")
    grid(axes)
    legend_outside(fig, axes)
    fig.suptitle(f"Fig. 8: Simulation II, wind (seed {runs[0].seed}; the same for every law)")
    return save(fig, out_dir / "fig8_sim2_wind.png")


def fig9_tracking(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> Path:
    t = runs[0].traj.t_s
    ref = scenario.reference(t)
    deg = in_degrees(runs)
    k_ang = 180.0 / np.pi if deg else 1.0
    fig = figure(figsize=(18, 9))
    gs = fig.add_gridspec(3, 4, width_ratios=(1.25, 1, 1, 1))
    ax_xy = fig.add_subplot(gs[:, 0])
    ax_xy.plot(ref[:, 0], ref[:, 1], label="reference", **REFERENCE)
    for r in runs:
        line(ax_xy, r.traj.x[:, 0], r.traj.x[:, 1], r.law, scale=0.8)
    ax_xy.set_xlabel("x [m]")
    ax_xy.set_ylabel("y [m]")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_title("path in the x–y plane", fontsize=10)
    pos = [fig.add_subplot(gs[i, 1]) for i in range(3)]
    err = [fig.add_subplot(gs[0, 2])]
    err += [fig.add_subplot(gs[i, 2], sharex=err[0], sharey=err[0]) for i in (1, 2)]
    att = [fig.add_subplot(gs[0, 3])]
    att += [fig.add_subplot(gs[i, 3], sharex=att[0], sharey=att[0]) for i in (1, 2)]
    for k, name in enumerate("xyz"):
        pos[k].plot(t, ref[:, k], **REFERENCE)
        for r in runs:
            line(pos[k], r.traj.t_s, r.traj.x[:, k], r.law, scale=0.8)
            line(err[k], r.traj.t_s, r.traj.x[:, k] - ref[:, k], r.law, scale=0.8)
            line(att[k], r.traj.t_s, r.traj.x[:, 3 + k] * k_ang, r.law, scale=0.8)
        pos[k].set_ylabel(f"{name} [m]")
        err[k].set_ylabel(f"error e_{name} [m]")
        att[k].set_ylabel(f"{'φθψ'[k]} [{angle_unit(deg)}]")
        err[k].set_yscale("symlog", linthresh=0.01)
    pos[0].set_title("position against the reference", fontsize=10)
    err[0].set_title("tracking error (symlog: linear within ±0.01 m)", fontsize=10)
    att[0].set_title("attitude roll, pitch, yaw (shared scale)", fontsize=10)
    for ax in (pos[-1], err[-1], att[-1]):
        ax.set_xlabel("time [s]")
    grid([ax_xy, *pos, *err, *att])
    legend_outside(fig, [ax_xy])
    fig.suptitle("Fig. 9: Simulation II, circle tracking")
    return save(fig, out_dir / "fig9_sim2_tracking.png")


def inputs_figure(runs: list[LawRun], title: str, path: Path) -> Path:
    """U1..U4 (rows) of every law (columns), each row on one y scale: the inputs of chattering laws fill
    solid bands, and side by side no law's band can hide another's."""
    n = len(runs)
    fig = figure(figsize=(4.2 * n + 1.5, 9))
    axes = fig.subplots(4, n, sharex=True, sharey="row", squeeze=False)
    for j, r in enumerate(runs):
        for i in range(4):
            line(axes[i, j], r.traj.t_s, r.traj.u[:, i], r.law, scale=0.6)
        axes[0, j].set_title(law_style(r.law).label, fontsize=10, color=law_style(r.law).color)
        axes[-1, j].set_xlabel("time [s]")
    for i in range(4):
        axes[i, 0].set_ylabel(INPUT_LABELS[i])
    grid(axes)
    fig.suptitle(f"{title} one y scale per input")
    return save(fig, path)


def chatter_figure(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> Path:
    table = chatter_table(scenario, runs)
    reversed_ = chatter_reversals(table)
    laws = list(table)
    units = ("N/s", "N/s", "N/s", "N·m/s")
    fig = figure(figsize=(13, 4.6))
    axes = fig.subplots(1, 4)
    for i, ax in enumerate(axes):
        vals = [table[law][i] for law in laws]
        for j, (law, v) in enumerate(zip(laws, vals, strict=True)):
            s = law_style(law)
            hatch = "//" if (i, law) in reversed_ else None
            finite = bool(np.isfinite(v))  # a run that blew up has no index: said, not drawn
            ax.bar(j, v if finite else 0.0, color=s.color, alpha=0.8, hatch=hatch, edgecolor="k", lw=0.6,
                   label=s.label)
            ax.text(j, v if finite else 0.0, f"{v:.3g}" if finite else "not finite\n(the run blew up)",
                    ha="center", va="bottom", fontsize=8)
        ax.set_xticks(range(len(laws)), [law_style(law).label for law in laws], fontsize=8)
        ax.set_ylim(0.0, 1.15 * max([v for v in vals if np.isfinite(v)] + [1e-12]))
        ax.set_title(f"U{i + 1}: total variation [{units[i]}]", fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    t0, t1 = sim2_window(scenario, runs)
    sta = [law_style(law).label for law in STA_LAWS if law in table]
    if reversed_:
        what = "; ".join(f"U{i + 1} {law_style(law).label}" for i, law in reversed_)
        verdict = f"hatched: a super-twisting law chatters at least as much as CSMC ({what})"
    elif "csmc" in table and sta:
        verdict = f"{' and '.join(sta)} chatter less than CSMC in every input"
    else:
        verdict = "no CSMC and super-twisting runs to compare"
    fig.suptitle(f"Simulation II: chattering index per input, Σ|ΔU|/T over {t0:g}–{t1:g} s (ours, not a paper "
                 f"figure)\n{verdict}", fontsize=10)
    return save(fig, out_dir / "sim2_chatter.png")


def sim2_window(scenario: Scenario, runs: list[LawRun]) -> tuple[float, float]:
    from sim_vehicle.paper.reproduce import sim2_metrics

    w = sim2_metrics(scenario, runs[0].traj)["window_s"]
    return float(w[0]), float(w[1])


def sim2_figures(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> list[Path]:
    return [fig7_noise(scenario, runs, out_dir), fig8_wind(scenario, runs, out_dir),
            fig9_tracking(scenario, runs, out_dir),
            inputs_figure(runs, "Fig. 10: Simulation II, control inputs;", out_dir / "fig10_sim2_inputs.png"),
            chatter_figure(scenario, runs, out_dir)]
