"""Controller internals from the ``CTL`` DEBUG_FLOAT_ARRAY (layout in the README, ENU/FLU, SI, rad).

The chattering index of each input (``controllers.metrics.chatter_index``: total variation per second of
U1..U4 over the hover window) and the sliding-surface slopes c of σ = c·e + ė (Eq. 7) per channel for the
phase plane. Slopes come from the vehicle's PARAM_VALUE messages in the log (``CSMC_C_<ch>`` for CSMC,
``STA_C_<ch>`` for TSTA and ASTRL) when the ground station downloaded them; otherwise they are recovered
from the CTL array itself when σ − ė = c·e holds exactly there (least squares, relative residual < 1e-3);
otherwise (and for PID, which has no sliding surface) they are reported as absent, never guessed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from controllers.metrics import chatter_index
from gcs.analysis.load import Flight, ctl_columns
from link.profile import Ctl, law_name

CHANNELS = ("x", "y", "z", "roll", "pitch", "yaw")
PARAM_SUFFIX = ("X", "Y", "Z", "ROLL", "PTCH", "YAW")
FIT_RTOL = 1e-3


@dataclass(frozen=True)
class ControllerReport:
    """Controller figures over ``window_s`` (vehicle s). ``chatter_index``: [U1, U2, U3, U4] total
    variation per second (N/s, N/s, N/s, N·m/s); ``slopes``: channel -> c (1/s) or None;
    ``slope_source``: channel -> "params", "ctl" or None."""

    law: str | None
    samples: int
    window_s: list[float]
    chatter_index: list[float] | None
    slopes: dict[str, float | None]
    slope_source: dict[str, str | None]

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def logged_params(flight: Flight) -> dict[str, float]:
    """The vehicle's last PARAM_VALUE per name in the log."""
    out: dict[str, float] = {}
    for _log, _pub, obj in flight.vehicle_messages("PARAM_VALUE"):
        name, value = obj.get("param_id"), obj.get("param_value")
        if isinstance(name, str) and isinstance(value, int | float):
            out[name] = float(value)
    return out


def fitted_slope(e: np.ndarray, edot: np.ndarray, sigma: np.ndarray) -> float | None:
    """c from σ = c·e + ė when the CTL samples satisfy it (least squares, relative residual < FIT_RTOL)."""
    ok = np.isfinite(e) & np.isfinite(edot) & np.isfinite(sigma)
    e, r = e[ok], (sigma - edot)[ok]
    denom = float(np.dot(e, e))
    if e.size < 3 or denom <= 1e-18:
        return None
    c = float(np.dot(e, r)) / denom
    scale = float(np.sqrt(np.mean(sigma[ok] ** 2))) + 1e-12
    resid = float(np.sqrt(np.mean((r - c * e) ** 2)))
    return c if c > 0 and resid <= FIT_RTOL * scale else None


def slopes(flight: Flight, law: str | None, ctl: np.ndarray) -> tuple[dict[str, float | None], dict[str, str | None]]:
    """Per channel (c, source) as in the module docstring. ``ctl``: the window's CTL rows, (C, 58)."""
    prefix = {"csmc": "CSMC_C_", "tsta": "STA_C_", "astrl": "STA_C_"}.get(law or "")
    params = logged_params(flight) if prefix else {}
    values: dict[str, float | None] = {}
    sources: dict[str, str | None] = {}
    for i, (ch, suffix) in enumerate(zip(CHANNELS, PARAM_SUFFIX, strict=True)):
        c = params.get(f"{prefix}{suffix}") if prefix else None
        src = "params" if c is not None else None
        if c is None and prefix:
            e, edot, sigma = ctl[:, Ctl.E], ctl[:, Ctl.EDOT], ctl[:, Ctl.SIGMA]
            c = fitted_slope(e[:, i], edot[:, i], sigma[:, i])
            src = "ctl" if c is not None else None
        values[ch], sources[ch] = c, src
    return values, sources


def window_rows(flight: Flight, window_s: tuple[float, float]) -> tuple[np.ndarray, np.ndarray] | None:
    """CTL (t_s, rows) inside the window, or None without CTL."""
    got = ctl_columns(flight)
    if got is None:
        return None
    t, data = got
    sel = (t >= window_s[0]) & (t <= window_s[1])
    return t[sel], data[sel]


def analyse_controller(flight: Flight, window_s: tuple[float, float]) -> ControllerReport | None:
    """Controller figures over the window (vehicle s); None when the log has no CTL array."""
    rows = window_rows(flight, window_s)
    if rows is None:
        return None
    t, data = rows
    law = law_name(float(np.median(data[:, Ctl.LAW]))) if t.size else None
    chatter = chatter_index(t, data[:, Ctl.U], *window_s) if t.size >= 2 and t[-1] > t[0] else None
    c, src = slopes(flight, law, data) if t.size else ({ch: None for ch in CHANNELS}, {ch: None for ch in CHANNELS})
    return ControllerReport(law=law, samples=int(t.size), window_s=[float(window_s[0]), float(window_s[1])],
                            chatter_index=chatter, slopes=c, slope_source=src)
