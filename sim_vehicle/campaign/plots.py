"""``--plot DIR``: ``campaign_distributions.png`` (rms_3d_m per law: box plot and the runs as dots) and, when
two or more laws ran, ``campaign_paired.png`` (histogram of the paired differences, one panel per pair).

With a ``--param`` sweep each law gets its own panel, its boxes labelled by the swept values only (the law is
the panel's title, a single swept name the x label), and the paired panels are laid out one row per law pair
and one column per parameter combination (wrapped at ``MAX_COLUMNS``), so that labels stay short and the
figure grows with the number of groups instead of its labels overlapping."""

from __future__ import annotations

from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np

from link.law_style import law_style
from sim_vehicle.campaign.report import group_label
from sim_vehicle.campaign.runner import PRIMARY_METRIC, Row
from sim_vehicle.campaign.spec import CampaignSpec

#: At most this many panels side by side; more wrap onto further rows.
MAX_COLUMNS = 4
#: Beyond this many boxes in one panel the tick labels are turned by 45°.
ROTATE_ABOVE = 6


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


def _values_label(spec: CampaignSpec, values: tuple[float, ...], *, sep: str = "\n") -> str:
    """``3.0`` for one swept name (it is the axis label), ``k1[2]=3.0`` + sep + ``alpha=0.4`` for several."""
    if len(values) == 1:
        return f"{values[0]:g}"
    return sep.join(f"{n}={v:g}" for n, v in zip(spec.param_names, values, strict=True))


def _box(ax: Any, data: list[list[float]], labels: list[str], laws: list[str], rng: np.random.Generator) -> None:
    """Box plots with the runs as jittered dots, each box in its law's colour (link/law_style.py)."""
    parts = ax.boxplot(data, tick_labels=labels, patch_artist=True, showfliers=False,  # every run is a dot
                       medianprops={"color": "k"})
    for i, (d, law) in enumerate(zip(data, laws, strict=True), start=1):
        color = law_style(law).color
        parts["boxes"][i - 1].set(facecolor=color, alpha=0.25, edgecolor=color)
        ax.plot(i + rng.uniform(-0.12, 0.12, len(d)), d, ".", color=color, alpha=0.6, zorder=3)
    if len(labels) > ROTATE_ABOVE:
        ax.tick_params(axis="x", labelrotation=45)
        for t in ax.get_xticklabels():
            t.set_horizontalalignment("right")
    ax.tick_params(axis="x", labelsize=8)


def _distributions(plt: Any, groups: dict[str, dict[int, float]], spec: CampaignSpec, path: Path) -> None:
    rng = np.random.default_rng(0)  # jitter only
    title = f"{spec.scenario}: {PRIMARY_METRIC} per run, seeds {spec.seeds[0]}:{spec.seeds[1]}"
    if not spec.params:
        labels = list(groups)
        fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(labels) + 2.0), 4.0), layout="constrained")
        _box(ax, [list(groups[g].values()) for g in labels], labels, [g.split(" ", 1)[0] for g in labels], rng)
        ax.set_ylabel(f"{PRIMARY_METRIC} [m]")
        ax.set_title(title, fontsize=10)
    else:
        laws = [law for law in spec.laws if any(group_label(law, spec, v) in groups for v in spec.param_grid())]
        grid = spec.param_grid()
        lines = len(spec.params)
        rotate = len(grid) > ROTATE_ABOVE  # then one turned line per label ("k1[2]=2, alpha=0.4")
        box_w = 0.6 if rotate else 0.45 + 0.35 * lines  # a box and its tick label, inches
        ncols = min(MAX_COLUMNS, len(laws))
        nrows = -(-len(laws) // ncols)
        panel_w = max(2.4, box_w * len(grid) + 0.8)
        panel_h = 3.0 + (0.4 + 0.5 * lines if rotate else 0.18 * lines)
        fig, axes = plt.subplots(nrows, ncols, figsize=(panel_w * ncols + 0.8, panel_h * nrows + 0.6),
                                 sharey=True, squeeze=False, layout="constrained")
        for ax, law in zip(axes.flat, laws, strict=False):
            present = [v for v in grid if group_label(law, spec, v) in groups]
            _box(ax, [list(groups[group_label(law, spec, v)].values()) for v in present],
                 [_values_label(spec, v, sep=", " if rotate else "\n") for v in present], [law] * len(present), rng)
            ax.set_title(law, fontsize=10, color=law_style(law).color)
            if lines == 1:
                ax.set_xlabel(spec.param_names[0], fontsize=9)
        for ax in axes.flat[len(laws):]:
            ax.set_visible(False)
        for ax in axes[:, 0]:
            ax.set_ylabel(f"{PRIMARY_METRIC} [m]")
        fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _pairs(groups: dict[str, dict[int, float]], spec: CampaignSpec) -> list[tuple[str, str, str, str]]:
    """(law a, law b, label a, label b) for every law pair at every parameter combination both have: law pair
    major, so that a row of the paired figure is one pair across the swept values."""
    out = []
    for la, lb in combinations(spec.laws, 2):
        for values in spec.param_grid():
            a, b = group_label(la, spec, values), group_label(lb, spec, values)
            if a in groups and b in groups:
                out.append((la, lb, a, b))
    return out


def _paired(plt: Any, groups: dict[str, dict[int, float]], spec: CampaignSpec,
            pairs: list[tuple[str, str, str, str]], path: Path) -> None:
    from matplotlib.ticker import MaxNLocator

    combos = len(spec.param_grid())
    ncols = min(MAX_COLUMNS, combos if combos > 1 else len(pairs))
    nrows = -(-len(pairs) // ncols)
    lines = len(spec.params) + 1
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.2 * ncols + 0.4, (2.2 + 0.2 * lines) * nrows + 0.6),
                             squeeze=False, layout="constrained")
    for ax, (la, lb, a, b) in zip(axes.flat, pairs, strict=False):
        common = sorted(set(groups[a]) & set(groups[b]))
        d = [groups[a][s] - groups[b][s] for s in common]
        ax.hist(d, bins=max(5, min(30, len(d) // 2)))
        ax.axvline(0.0, color="k", lw=0.8)
        values = a[len(la) + 1:]  # "k1[2]=2.0,alpha=0.4" or "" (group_label: "<law> <values>")
        ax.set_title(f"{la} − {lb}\n" + (f"{values.replace(',', ', ')}, " if values else "") + f"n={len(d)}",
                     fontsize=9)
        ax.xaxis.set_major_locator(MaxNLocator(nbins=4))
        ax.tick_params(labelsize=8)
        ax.set_xlabel(f"Δ {PRIMARY_METRIC} [m] (< 0: {la} better)", fontsize=8)
    for ax in axes.flat[len(pairs):]:
        ax.set_visible(False)
    fig.suptitle(f"{spec.scenario}: paired {PRIMARY_METRIC} differences over common seeds", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_plots(rows: list[Row], spec: CampaignSpec, out_dir: Path) -> list[Path]:
    """Write the figures into ``out_dir``; returns their paths."""
    plt = _plt()
    groups = _by_group(rows, spec)
    paths = [out_dir / "campaign_distributions.png"]
    _distributions(plt, groups, spec, paths[-1])
    pairs = _pairs(groups, spec)
    if pairs:
        paths.append(out_dir / "campaign_paired.png")
        _paired(plt, groups, spec, pairs, paths[-1])
    return paths
