"""``--plot DIR``: ``campaign_distributions.png`` (rms_3d_m per law: box plot and the runs as dots) and, when
two or more laws ran, ``campaign_paired.png`` (histogram of the paired differences, one panel per pair)."""

from __future__ import annotations

from itertools import combinations
from pathlib import Path

import numpy as np

from sim_vehicle.campaign.report import group_label
from sim_vehicle.campaign.runner import PRIMARY_METRIC, Row
from sim_vehicle.campaign.spec import CampaignSpec


def _plt():  # noqa: ANN202 - matplotlib's pyplot module
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _by_group(rows: list[Row], spec: CampaignSpec) -> dict[str, dict[int, float]]:
    out: dict[str, dict[int, float]] = {}
    for r in rows:
        v = r.get(PRIMARY_METRIC)
        if isinstance(v, float) and np.isfinite(v):
            values = tuple(float(r[n]) for n in spec.param_names)
            out.setdefault(group_label(r["law"], spec, values), {})[r["seed"]] = v
    return out


def write_plots(rows: list[Row], spec: CampaignSpec, out_dir: Path) -> list[Path]:
    """Write the figures into ``out_dir``; returns their paths."""
    plt = _plt()
    groups = _by_group(rows, spec)
    labels = list(groups)
    paths: list[Path] = []
    fig, ax = plt.subplots(figsize=(max(4.0, 1.4 * len(labels) + 2.0), 4.0))
    data = [list(groups[g].values()) for g in labels]
    ax.boxplot(data, tick_labels=labels)
    rng = np.random.default_rng(0)  # jitter only
    for i, d in enumerate(data, start=1):
        ax.plot(i + rng.uniform(-0.12, 0.12, len(d)), d, ".", alpha=0.5)
    ax.set_ylabel(f"{PRIMARY_METRIC} [m]")
    ax.set_title(f"{spec.scenario}: {PRIMARY_METRIC} per run, seeds {spec.seeds[0]}:{spec.seeds[1]}")
    fig.tight_layout()
    paths.append(out_dir / "campaign_distributions.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    pairs = [(a, b) for values in spec.param_grid()
             for a, b in combinations([group_label(law, spec, values) for law in spec.laws], 2)
             if a in groups and b in groups]
    if pairs:
        fig, axes = plt.subplots(1, len(pairs), figsize=(3.6 * len(pairs), 3.4), squeeze=False)
        for ax, (a, b) in zip(axes[0], pairs, strict=True):
            common = sorted(set(groups[a]) & set(groups[b]))
            d = [groups[a][s] - groups[b][s] for s in common]
            ax.hist(d, bins=max(5, min(30, len(d) // 2)))
            ax.axvline(0.0, color="k", lw=0.8)
            ax.set_title(f"{a} − {b} (n={len(d)})", fontsize=9)
            ax.set_xlabel(f"Δ {PRIMARY_METRIC} [m] (< 0: {a.split()[0]} better)")
        fig.tight_layout()
        paths.append(out_dir / "campaign_paired.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths
