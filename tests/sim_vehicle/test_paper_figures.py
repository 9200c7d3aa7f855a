"""``reproduce --plot``'s figures: the files each scenario writes, the numbers they draw (computed, never
pixels), the units of their axes, the one palette, and the README's list of them.

Figures are drawn from short runs, in process; the figures' artists (labels, line styles) are read from
the figure objects, caught before they are closed."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from controllers.presets import preset
from link.law_style import LAW_STYLES, law_style, line_kwargs
from link.profile import LAW_NAMES
from sim_vehicle.paper import plots, plots_exp1, plots_sim2, plotting
from sim_vehicle.paper.plots import FIGURES, adaptive_gain_curve, phase_plane
from sim_vehicle.paper.plots_sim2 import chatter_reversals, chatter_table
from sim_vehicle.paper.reproduce import LawRun, reproduce
from sim_vehicle.paper.scenarios import SCENARIOS, exp1, sim2
from sim_vehicle.paper.simulate import disturbances, simulate

ROOT = Path(__file__).resolve().parents[2]
PNG = b"\x89PNG\r\n\x1a\n"
FILES = {
    "sim1": ["fig3_adaptive_gain.png", "fig4_sim1_roll.png", "fig5_sim1_input.png"],
    "sim2": ["fig7_sim2_noise.png", "fig8_sim2_wind.png", "fig9_sim2_tracking.png", "fig10_sim2_inputs.png",
             "sim2_chatter.png"],
    "exp1": ["fig12_exp1_track.png", "fig13_exp1_position_attitude.png", "exp1_inputs.png"],
}
DURATION_S = {"sim1": 6.0, "sim2": 4.0, "exp1": 6.0}


@pytest.fixture
def caught(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """Figures by file name, kept open (each module's ``save`` still writes the file, then hands it over)."""
    figs: dict[str, Any] = {}

    def keep(fig: Any, path: Path) -> Path:
        fig.savefig(path, dpi=40)
        figs[path.name] = fig
        return path

    for module in (plots, plots_sim2, plots_exp1):
        monkeypatch.setattr(module, "save", keep)
    yield figs
    for fig in figs.values():
        plotting.plt().close(fig)


@pytest.mark.parametrize("scenario", ["sim1", "sim2", "exp1"])
def test_every_figure_file_is_written(scenario: str, tmp_path: Path, caught: dict[str, Any]) -> None:
    _, runs = reproduce(scenario, ("csmc", "tsta", "astrl"), duration_s=DURATION_S[scenario])
    paths = FIGURES[scenario](SCENARIOS[scenario](), runs, tmp_path)
    assert [p.name for p in paths] == FILES[scenario]
    for p in paths:
        assert p.read_bytes()[:8] == PNG


def _labels(fig: Any) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes] + [ax.get_xlabel() for ax in fig.axes]


def test_sigma_axis_follows_the_gains_units(tmp_path: Path, caught: dict[str, Any]) -> None:
    for name, unit, other in (("paper-sim1", "deg/s", "rad/s"), ("default", "rad/s", "deg/s")):
        _, runs = reproduce("sim1", ("tsta", "astrl"), preset_name=name, duration_s=6.0)
        plots.fig4_roll(SCENARIOS["sim1"](), runs, tmp_path)
        labels = _labels(caught["fig4_sim1_roll.png"])
        sigma = next(lab for lab in labels if "σ4" in lab)
        assert unit in sigma and other not in sigma, (name, sigma)
        plotting.plt().close(caught.pop("fig4_sim1_roll.png"))


def test_mixed_units_are_converted_to_si() -> None:
    """PID never works in degrees: drawn with degree-mode laws, every law's σ is shown in rad/s."""
    _, runs = reproduce("sim1", ("astrl", "pid"), duration_s=6.0)
    assert plotting.logs_degrees(runs[0]) and not plotting.logs_degrees(runs[1])
    assert not plotting.in_degrees(runs)
    np.testing.assert_allclose(runs[0].traj.sigma[:, 3] * plotting.attitude_scale(runs[0], False),
                               np.radians(runs[0].traj.sigma[:, 3]))
    assert plotting.attitude_scale(runs[1], False) == 1.0


def test_phase_plane_is_the_logged_surface_and_ends_on_the_sliding_line() -> None:
    _, runs = reproduce("sim1", ("csmc", "tsta", "astrl"))
    for r in runs:
        e, edot, c = phase_plane(r, degrees=True)
        assert c == 5.0  # Table 2
        np.testing.assert_allclose(c * e + edot, r.traj.sigma[:, 3], atol=1e-9)  # σ = c·e + ė, in deg/s
        after = r.traj.t_s >= 4.0
        assert np.min(e[after]) == pytest.approx(-30.0, abs=0.01)  # the step, in degrees
        # on the line σ = 0 at the end: TSTA/ASTRL within 0.05 deg/s (docs/paper.md §3.5 R-4); CSMC chatters
        # about it within one step of its switching gain, k·h = 60 · 0.01 deg/s
        assert abs(c * e[-1] + edot[-1]) < (0.6 if r.law == "csmc" else 0.05), r.law


def test_fig3_adaptive_gain_curves() -> None:
    s = np.linspace(-10.0, 10.0, 401)
    for alpha, beta in ((0.5, 0.9), (0.9, 0.4), (0.1, 3.0)):
        lv = adaptive_gain_curve(s, alpha, beta)
        assert lv[200] == 1.0  # L(0) = 1
        np.testing.assert_allclose(lv, lv[::-1])  # symmetric in σ
        assert np.all(lv >= alpha) and np.all(np.diff(lv[200:]) <= 0.0)  # > α, falling with |σ|
    assert adaptive_gain_curve(np.array([1.0, 10.0]), 0.5, 0.9) == pytest.approx([0.684, 0.5002], abs=1e-3)


def test_the_noise_and_wind_drawn_are_those_flown() -> None:
    sc = sim2()
    tr = simulate(sc, preset("paper-sim2", "astrl"), seed=3, duration_s=2.0)
    noise, wind = disturbances(sc, 3, tr.t_s.size)
    np.testing.assert_array_equal(wind, tr.wind_m_s)
    assert np.std(noise[:, 3]) == pytest.approx(1e-3, rel=0.2)  # angle noise, docs/paper.md §6
    assert np.all(np.abs(wind) <= np.array([0.5, 0.8, 0.5]) + 1e-12)
    assert not np.array_equal(disturbances(sc, 4, tr.t_s.size)[0], noise)


def test_chatter_reversed_for_u4_under_table4_gains() -> None:
    """Table 4's gains: TSTA and ASTRL chatter less than CSMC in U1..U3 and more in U4 (README)."""
    doc, runs = reproduce("sim2", ("csmc", "tsta", "astrl"))
    table = chatter_table(sim2(), runs)
    assert table == {law: m["chatter_index"] for law, m in doc["laws"].items()}  # the JSON's numbers
    assert chatter_reversals(table) == [(3, "tsta"), (3, "astrl")]
    assert chatter_reversals({"tsta": table["tsta"]}) == []  # nothing to compare with


def test_exp1_zoom_keeps_the_laws_that_hold() -> None:
    sc = exp1()
    runs = [LawRun(law, preset("default", law), simulate(sc, preset("default", law), duration_s=8.0))
            for law in ("tsta", "astrl")]
    half = plots_exp1.zoom_half_width_m(sc, runs)
    assert half >= 0.15
    obj = np.asarray(sc.meta["objective_enu_m"])
    for r in runs:
        sel = r.traj.t_s >= 5.0
        d = np.hypot(*(r.traj.x[sel, :2] - obj[:2]).T)
        assert np.mean(d <= half) >= 0.5


def test_one_palette_the_papers_styles_and_nothing_hidden(tmp_path: Path, caught: dict[str, Any]) -> None:
    assert set(LAW_STYLES) == set(LAW_NAMES)
    assert (law_style("csmc").color, law_style("csmc").linestyle) == ("tab:green", "-.")
    assert (law_style("tsta").color, law_style("tsta").linestyle) == ("tab:blue", ":")
    assert (law_style("astrl").color, law_style("astrl").linestyle) == ("tab:red", "-")
    looks = {(s.color, s.linestyle) for s in LAW_STYLES.values()}
    assert len(looks) == len(LAW_STYLES)  # four distinct looks
    # TSTA's dotted line lies over ASTRL's solid one and is wider, so the red shows between the dots
    assert law_style("tsta").zorder > law_style("astrl").zorder
    assert law_style("tsta").linewidth > law_style("astrl").linewidth
    assert law_style("lqr").label == "lqr"
    _, runs = reproduce("sim1", ("csmc", "tsta", "astrl", "pid"), duration_s=6.0)
    plots.fig4_roll(SCENARIOS["sim1"](), runs, tmp_path)
    fig = caught["fig4_sim1_roll.png"]
    drawn = {ln.get_label(): (ln.get_color(), ln.get_linestyle()) for ln in fig.axes[0].get_lines()}
    for law in ("csmc", "tsta", "astrl", "pid"):
        kw = line_kwargs(law)
        assert drawn[kw["label"]] == (kw["color"], kw["linestyle"]), law
    assert all(ax.get_legend() is None for ax in fig.axes) and fig.legends  # the legend is outside the axes


def test_readme_lists_every_figure() -> None:
    """The README's figure table names every file, with the paper's figure number where it is one."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    for names in FILES.values():
        for name in names:
            m = re.match(r"fig(\d+)_", name)
            row = next((line for line in text.splitlines() if f"`{name}`" in line and line.startswith("|")), None)
            assert row is not None, name
            if m:
                assert f"Fig. {m.group(1)}" in row, row
