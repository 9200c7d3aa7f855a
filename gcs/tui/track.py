"""Top-down track plot (plotext braille canvas with axes): the last 30 s of track, the objective point,
the mission's waypoints, the fence (inclusion outlines green, exclusion red), the rally points (``R``) and
the wind arrow. East right, north up, metres, equal scale on both axes.

``TrackPlot.show(view)`` takes a :class:`TrackView` (plain data); ``plot_limits`` is the pure part.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from textual_plotext import PlotextPlot

from gcs.client.geofence import FenceShape, shape_outline

#: Smallest half-span of the axes, m.
MIN_HALF_SPAN_M = 1.5
#: Coordinates beyond this (m) are not plotted: no local track is this far, and the limits stay finite.
MAX_ABS_M = 1e7


def _ok(x: float, y: float) -> bool:
    return math.isfinite(x) and math.isfinite(y) and abs(x) <= MAX_ABS_M and abs(y) <= MAX_ABS_M


def finite_points(points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """``points`` without those with a non-finite or absurd coordinate."""
    return [(float(x), float(y)) for x, y in points if _ok(x, y)]


@dataclass(frozen=True)
class TrackView:
    """What the plot shows: track (east, north lists, m), the vehicle now, objective, waypoints (E, N),
    wind toward (east, north) m/s, the mission's current waypoint index, the fence's shapes and the rally
    points (E, N)."""

    east_m: Sequence[float]
    north_m: Sequence[float]
    objective_en_m: tuple[float, float] | None = None
    waypoints_en_m: Sequence[tuple[float, float]] = ()
    wind_toward_en_m_s: tuple[float, float] | None = None
    current_waypoint: int | None = None
    fence: Sequence[FenceShape] = ()
    rally_en_m: Sequence[tuple[float, float]] = ()


def nice_ticks(lo: float, hi: float, count: int = 4) -> list[float]:
    """Round tick values (1, 2 or 5 × 10^k apart) inside [lo, hi]: about ``count``, at least two.
    Non-finite limits (or a span that overflows) give no ticks."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or not math.isfinite(hi - lo):
        return []
    if not hi > lo:
        return [lo]
    mag = 10.0 ** math.floor(math.log10((hi - lo) / max(count, 1)))
    steps = [m * mag for m in (10.0, 5.0, 2.0, 1.0, 0.5, 0.2, 0.1)]
    best: list[float] = []
    for step in steps:  # the step whose tick count is nearest ``count``, coarser on ties, two at least
        first = math.ceil(lo / step) * step
        ticks = [round(first + i * step, 10) + 0.0 for i in range(int((hi - first) / step + 1e-9) + 1)]
        if len(ticks) >= 2 and (not best or abs(len(ticks) - count) < abs(len(best) - count)):
            best = ticks
    return best or [lo, hi]


#: Rows of the track panel from which the axes get their labels (``E m``, ``N m``: one row).
LABELS_MIN_ROWS = 10


def plot_limits(points: Sequence[tuple[float, float]], width_cells: int, height_cells: int) -> tuple[
        tuple[float, float], tuple[float, float]]:
    """x and y limits around ``points`` with the same metres per braille dot on both axes.

    A braille cell is 2 dots wide and 4 tall and about twice as tall as wide, so a dot is square; the
    plot area is about ``width_cells − 6`` by ``height_cells − 4`` cells (frame, ticks and axis labels).
    Points with a non-finite or absurd coordinate (beyond ``MAX_ABS_M``) are left out.
    """
    pts = finite_points(points)
    xs = [p[0] for p in pts] or [0.0]
    ys = [p[1] for p in pts] or [0.0]
    cx, cy = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2
    half_x = max((max(xs) - min(xs)) / 2 * 1.15, MIN_HALF_SPAN_M)
    half_y = max((max(ys) - min(ys)) / 2 * 1.15, MIN_HALF_SPAN_M)
    dots_x = max(2 * (width_cells - 6), 2)
    dots_y = max(4 * (height_cells - 4), 4)
    per_dot = max(2 * half_x / dots_x, 2 * half_y / dots_y)
    half_x, half_y = per_dot * dots_x / 2, per_dot * dots_y / 2
    return (cx - half_x, cx + half_x), (cy - half_y, cy + half_y)


class TrackPlot(PlotextPlot):
    """The track panel; call :meth:`show` at the screen's refresh rate."""

    DEFAULT_CSS = """
    TrackPlot {
        width: 1fr;
        height: 1fr;
    }
    """

    def show(self, view: TrackView) -> None:
        plt = self.plt
        plt.clear_data()
        plt.clear_figure()
        track = finite_points(list(zip(view.east_m, view.north_m, strict=True)))
        waypoints = finite_points(view.waypoints_en_m)
        objective = view.objective_en_m if view.objective_en_m is not None and _ok(*view.objective_en_m) else None
        outlines = [(s.inclusion, finite_points(shape_outline(s))) for s in view.fence]
        rally = finite_points(view.rally_en_m)
        pts = track + waypoints + ([objective] if objective is not None else []) + rally
        pts += [p for _, line in outlines for p in line]
        # a short panel (80x24: 6 rows) spends no row on the axis labels: the title says "E, N m" instead
        labelled = self.size.height >= LABELS_MIN_ROWS
        self.border_title = "Track 30 s" if labelled else "Track 30 s (E, N m)"
        (x0, x1), (y0, y1) = plot_limits(pts, self.size.width, self.size.height + (0 if labelled else 1))
        plt.xlim(x0, x1)
        plt.ylim(y0, y1)
        xt = nice_ticks(x0, x1, max(2, self.size.width // 12))
        yt = nice_ticks(y0, y1, max(2, self.size.height // 4))
        plt.xticks(xt, [f"{v:g}" for v in xt])
        plt.yticks(yt, [f"{v:g}" for v in yt])
        if labelled:
            plt.xlabel("E m")
            plt.ylabel("N m")
        if waypoints:
            wx = [w[0] for w in waypoints]
            wy = [w[1] for w in waypoints]
            plt.plot(wx, wy, marker="dot", color="gray")
            for i, (x, y) in enumerate(view.waypoints_en_m):  # numbered as in the mission
                if not _ok(x, y):
                    continue
                style = "bold" if i == view.current_waypoint else "default"
                plt.text(str(i + 1), x, y, color="yellow", style=style)
        for inclusion, line in outlines:
            if len(line) >= 2:
                plt.plot([p[0] for p in line], [p[1] for p in line], marker="braille",
                         color="green" if inclusion else "red")
        for x, y in rally:
            plt.text("R", x, y, color="magenta")
        dot = (x1 - x0) / max(2 * (self.size.width - 6), 2)  # m per braille dot
        if track:
            plt.plot([p[0] for p in track], [p[1] for p in track], marker="braille", color="cyan")
        if objective is not None:  # a braille cross over the track, under the vehicle
            ox, oy = objective
            plt.plot([ox - 3 * dot, ox + 3 * dot], [oy - 3 * dot, oy + 3 * dot], marker="braille", color="red")
            plt.plot([ox - 3 * dot, ox + 3 * dot], [oy + 3 * dot, oy - 3 * dot], marker="braille", color="red")
        if track:  # the vehicle: a braille diamond, drawn at dot resolution like the track
            vx, vy = track[-1]
            ring = [(vx + dx * dot, vy + dy * dot) for dx, dy in ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1),
                                                                    (2, 0), (-2, 0), (0, 2), (0, -2))]
            plt.scatter([r[0] for r in ring], [r[1] for r in ring], marker="braille", color="white")
        if view.wind_toward_en_m_s is not None:
            self._wind_arrow(view.wind_toward_en_m_s, (x0, x1), (y0, y1))
        self.refresh()

    def _wind_arrow(self, toward: tuple[float, float], xl: tuple[float, float], yl: tuple[float, float]) -> None:
        """An arrow in the top-left quarter pointing where the wind blows (its speed is in the panel's
        subtitle): a braille shaft from a ``o`` tail to a ``*`` head."""
        speed = math.hypot(*toward)
        if not (math.isfinite(speed) and speed >= 0.05):
            return
        length = 0.3 * min(xl[1] - xl[0], yl[1] - yl[0])
        cx, cy = xl[0] + 0.2 * (xl[1] - xl[0]), yl[0] + 0.7 * (yl[1] - yl[0])
        dx, dy = toward[0] / speed * length / 2, toward[1] / speed * length / 2
        self.plt.plot([cx - dx, cx + dx], [cy - dy, cy + dy], marker="braille", color="green")
        self.plt.scatter([cx - dx], [cy - dy], marker="o", color="green")
        self.plt.scatter([cx + dx], [cy + dy], marker="*", color="green")
