"""PNG figures in the style of the paper's Figures 4, 5, 9, 10 (and 12, 13 for Experiment I).

File names (one per figure, written into the ``--plot`` directory):

* sim1: ``fig4_sim1_roll.png`` (roll response and sliding surface), ``fig5_sim1_input.png`` (U2 per law)
* sim2: ``fig9_sim2_tracking.png`` (path and x, y, z against the reference), ``fig10_sim2_inputs.png`` (U1..U4)
* exp1: ``fig12_exp1_position.png`` (hover error per axis, wind), ``fig13_exp1_inputs.png`` (U1..U4)
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sim_vehicle.paper.reproduce import LawRun
    from sim_vehicle.paper.scenarios import Scenario

COLORS = {"csmc": "tab:blue", "tsta": "tab:orange", "astrl": "tab:red", "pid": "tab:green"}
LABELS = {"csmc": "CSMC", "tsta": "TSTA", "astrl": "ASTRL", "pid": "PID"}
INPUT_LABELS = ("U1 [N]", "U2 [N]", "U3 [N]", "U4 [N·m]")


def _plt():  # noqa: ANN202 - matplotlib's pyplot module
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:  # noqa: ANN001
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    _plt().close(fig)
    return path


def _inputs_figure(runs: list[LawRun], title: str, path: Path) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    for i, ax in enumerate(axes):
        for r in runs:
            ax.plot(r.traj.t_s, r.traj.u[:, i], lw=0.7, color=COLORS[r.law], label=LABELS[r.law])
        ax.set_ylabel(INPUT_LABELS[i])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", ncol=len(runs))
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def sim1_figures(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> list[Path]:
    plt = _plt()
    t_step, amp = float(scenario.meta["t_step_s"]), float(scenario.meta["step_deg"])  # type: ignore[arg-type]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    t = runs[0].traj.t_s
    a1.plot(t, np.where(t >= t_step, amp, 0.0), "k--", lw=1, label="reference")
    for r in runs:
        a1.plot(r.traj.t_s, np.degrees(r.traj.x[:, 3]), color=COLORS[r.law], label=LABELS[r.law])
        a2.plot(r.traj.t_s, r.traj.sigma[:, 3], color=COLORS[r.law], label=LABELS[r.law])
    a1.set_ylabel("roll φ [deg]")
    a1.set_title("Simulation I: roll step response (cf. paper Fig. 4)")
    a1.legend()
    a1.grid(alpha=0.3)
    a2.set_ylabel("sliding surface σ4 [deg/s]")
    a2.set_xlabel("time [s]")
    a2.grid(alpha=0.3)
    p1 = _save(fig, out_dir / "fig4_sim1_roll.png")
    fig, axes = plt.subplots(len(runs), 1, figsize=(9, 2.4 * len(runs) + 1), sharex=True, squeeze=False)
    for ax, r in zip(axes[:, 0], runs, strict=True):
        ax.plot(r.traj.t_s, r.traj.u[:, 1], color=COLORS[r.law], lw=0.8)
        ax.set_ylabel(f"{LABELS[r.law]}\nU2 [N]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title("Simulation I: roll input U2 (cf. paper Fig. 5)")
    axes[-1, 0].set_xlabel("time [s]")
    p2 = _save(fig, out_dir / "fig5_sim1_input.png")
    return [p1, p2]


def sim2_figures(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> list[Path]:
    plt = _plt()
    t = runs[0].traj.t_s
    ref = scenario.reference(t)
    fig = plt.figure(figsize=(11, 8))
    ax_xy = fig.add_subplot(2, 2, 1)
    ax_xy.plot(ref[:, 0], ref[:, 1], "k--", lw=1, label="reference")
    for r in runs:
        ax_xy.plot(r.traj.x[:, 0], r.traj.x[:, 1], color=COLORS[r.law], lw=0.8, label=LABELS[r.law])
    ax_xy.set_xlabel("x [m]")
    ax_xy.set_ylabel("y [m]")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.legend(fontsize=8)
    ax_xy.set_title("Simulation II: path (cf. paper Fig. 9)")
    for k, name in enumerate("xyz"):
        ax = fig.add_subplot(2, 2, 2 + k)
        ax.plot(t, ref[:, k], "k--", lw=1)
        for r in runs:
            ax.plot(r.traj.t_s, r.traj.x[:, k], color=COLORS[r.law], lw=0.8)
        ax.set_ylabel(f"{name} [m]")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    p1 = _save(fig, out_dir / "fig9_sim2_tracking.png")
    p2 = _inputs_figure(runs, "Simulation II: control inputs (cf. paper Fig. 10)", out_dir / "fig10_sim2_inputs.png")
    return [p1, p2]


def exp1_figures(scenario: Scenario, runs: list[LawRun], out_dir: Path) -> list[Path]:
    plt = _plt()
    obj = np.asarray(scenario.meta["objective_enu_m"], dtype=float)  # type: ignore[arg-type]
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    for k, name in enumerate(("east", "north", "up")):
        for r in runs:
            axes[k].plot(r.traj.t_s, r.traj.x[:, k] - obj[k], color=COLORS[r.law], lw=0.8, label=LABELS[r.law])
        axes[k].set_ylabel(f"error {name} [m]")
        axes[k].grid(alpha=0.3)
    w = runs[0].traj.wind_m_s
    axes[3].plot(runs[0].traj.t_s, np.hypot(w[:, 0], w[:, 1]), color="gray", lw=0.8)
    axes[3].set_ylabel("wind speed [m/s]")
    axes[3].set_xlabel("time [s]")
    axes[0].legend(ncol=len(runs))
    axes[0].set_title("Experiment I (emulated): hover error at the objective (cf. paper Fig. 12)")
    p1 = _save(fig, out_dir / "fig12_exp1_position.png")
    p2 = _inputs_figure(runs, "Experiment I (emulated): control inputs (cf. paper Fig. 13)",
                        out_dir / "fig13_exp1_inputs.png")
    return [p1, p2]


FIGURES = {"sim1": sim1_figures, "sim2": sim2_figures, "exp1": exp1_figures}
