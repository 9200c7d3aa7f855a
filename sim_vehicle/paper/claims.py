"""The paper's Section 5 claims, each decided on the figures of one run (the report's "What holds" list).

Every verdict is computed from the documents ``reproduce`` and ``reproduce_models`` return; the rule that
decides each claim is stated beside it (``Claim.rule``), so a reader can check it against the tables. A claim is
``True`` (holds), ``False`` (does not hold) or ``None`` (a figure it needs is missing: a run too short or
diverged). The rules are ours: the paper states these claims in words.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from sim_vehicle.paper.sim1_table3 import order

PAPER_LAWS = ("csmc", "tsta", "astrl")
#: A figure of Table 3 counts as reproduced within this relative distance of the paper's.
TABLE3_REL_TOL = 0.10
#: Simulation I: a peak above 30.6° (the 2 % band) is an overshoot (as sim1_table3.fig4_shape).
OVERSHOOT_DEG = 30.6
#: "CSMC chatters, TSTA and ASTRL do not": CSMC's chatter count at least this many times each STA law's (+1).
CHATTER_FACTOR = 10
#: Experiment I "bounded": no law leaves the objective by more than this during the gust window (m).
BOUND_M = 1.0
#: Experiment I "CSMC keeps a steady z error": CSMC's mean |e_z| at least this and ≥ Z_FACTOR × the STA laws'.
Z_MIN_M = 0.01
Z_FACTOR = 2.0


@dataclass(frozen=True)
class Claim:
    scenario: str
    claim: str  # the paper's claim, in our words
    rule: str  # how we decide it
    holds: bool | None
    evidence: str  # the numbers that decide it

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _g(v: Any, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if not isinstance(v, float):
        return str(v)
    if abs(v) >= 10 ** nd:  # no exponent: 7810 mm, not 7.81e+03
        return f"{v:.0f}"
    return f"{v:.{nd}g}"


def _laws(doc: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {k: v for k, v in doc["laws"].items() if k in PAPER_LAWS}


def _have(values: dict[str, Any]) -> bool:
    return len(values) == len(PAPER_LAWS) and all(v is not None for v in values.values())


def sim1_claims(doc: dict[str, Any], vs_table3: dict[str, Any] | None) -> list[Claim]:
    laws = _laws(doc)
    out: list[Claim] = []
    settle = {k: m["settling_2pct_s"] for k, m in laws.items()}
    o = order(settle) if _have(settle) else None
    out.append(Claim("sim1", "ASTRL settles fastest, then TSTA, then CSMC (Table 3: 4.41 < 5.11 < 7.05 s)",
                     "2 % settling order astrl<tsta<csmc", None if o is None else o == "astrl<tsta<csmc",
                     f"settling {o}: " + ", ".join(f"{k} {_g(v)} s" for k, v in settle.items())))
    arr = {k: m["arrival_s"] for k, m in laws.items()}
    ok = None if not _have(arr) else arr["astrl"] <= arr["tsta"] < arr["csmc"]
    out.append(Claim("sim1", "ASTRL and TSTA arrive before CSMC (Table 3: 3.47 = 3.47 < 3.60 s)",
                     "arrival astrl ≤ tsta < csmc", ok, ", ".join(f"{k} {_g(v)} s" for k, v in arr.items())))
    peaks = {k: m["peak_deg"] for k, m in laws.items()}
    if _have(peaks):
        over = all(p > OVERSHOOT_DEG for p in peaks.values())
        ok = over and order(peaks) == "astrl<tsta<csmc"
    else:
        ok = None
    out.append(Claim("sim1", "every law overshoots, CSMC most and ASTRL least (Table 3: 50.57 > 37.17 > 30.82°)",
                     f"every peak > {OVERSHOOT_DEG}° and peak order astrl<tsta<csmc", ok,
                     ", ".join(f"{k} {_g(v, 4)}°" for k, v in peaks.items())))
    if vs_table3 is not None:
        worst = vs_table3["worst_rel_distance"]
        ok = None if worst is None or vs_table3["missing"] else worst <= TABLE3_REL_TOL
        out.append(Claim("sim1", "Table 3's nine figures", f"each within {TABLE3_REL_TOL:.0%} of the paper's", ok,
                         "worst |ours − paper|/paper " + ", ".join(
                             f"{k} {_g(v, 2)}" for k, v in vs_table3["worst_rel_by_figure"].items())))
    cc = {k: m["chatter_count"] for k, m in laws.items()}
    ok = None if not _have(cc) else all(cc["csmc"] >= CHATTER_FACTOR * (cc[k] + 1) for k in ("tsta", "astrl"))
    out.append(Claim("sim1", "CSMC's input U2 chatters after settling, TSTA's and ASTRL's do not",
                     f"CSMC's chatter count ≥ {CHATTER_FACTOR} × (each STA law's + 1)", ok,
                     ", ".join(f"{k} {v}" for k, v in cc.items())))
    return out


def sim2_claims(doc: dict[str, Any], window_tilt_deg: dict[str, float]) -> list[Claim]:
    """``window_tilt_deg``: each law's max |φ|, |θ| over the metric window (the JSON's is the whole run's)."""
    laws = _laws(doc)
    out: list[Claim] = []
    conv = {k: m["convergence_s"] for k, m in laws.items()}
    ok = None if not _have(conv) else conv["astrl"] <= min(conv["tsta"], conv["csmc"])
    out.append(Claim("sim2", "ASTRL converges fastest", "convergence (3-D error stays < 0.1 m) earliest for ASTRL",
                     ok, ", ".join(f"{k} {_g(v)} s" for k, v in conv.items())))
    z = {k: m["rms_m"][2] for k, m in laws.items()}
    ok = None if not _have(z) else z["astrl"] <= min(z["tsta"], z["csmc"])
    out.append(Claim("sim2", "ASTRL handles z best", "ASTRL's z RMS over the window the lowest (ties hold)", ok,
                     ", ".join(f"{k} {_g(1000 * v)} mm" for k, v in z.items())))
    tilt: dict[str, Any] = {k: window_tilt_deg.get(k) for k in laws}
    whole = {k: m["max_tilt_deg"] for k, m in laws.items()}
    ok = None if not _have(tilt) else max(tilt["tsta"], tilt["astrl"]) < tilt["csmc"]
    out.append(Claim("sim2", "TSTA's and ASTRL's roll and pitch are less perturbed than CSMC's",
                     "max |φ|, |θ| over the window (tracking under noise and wind) lower than CSMC's", ok,
                     ", ".join(f"{k} {_g(v)}°" for k, v in tilt.items())
                     + " (whole run, the approach included: " + ", ".join(f"{k} {_g(v)}°" for k, v in whole.items())
                     + ")"))
    out.append(_chatter_claim("sim2", {k: m["chatter_index"] for k, m in laws.items()}))
    return out


def _chatter_claim(scenario: str, tv: dict[str, list[float] | None]) -> Claim:
    if not _have(tv):
        return Claim(scenario, "TSTA and ASTRL reduce chattering in all inputs", "", None, "—")
    worse = [f"U{i + 1}" for i in range(4) if max(tv["tsta"][i], tv["astrl"][i]) >= tv["csmc"][i]]  # type: ignore[index]
    ev = "; ".join(f"U{i + 1} " + "/".join(_g(tv[k][i]) for k in PAPER_LAWS) for i in range(4))  # type: ignore[index]
    return Claim(scenario, "TSTA and ASTRL reduce chattering in all inputs",
                 "each input's total variation per second below CSMC's for both STA laws", not worse,
                 f"csmc/tsta/astrl {ev}" + (f"; not in {', '.join(worse)}" if worse else ""))


def exp1_claims(doc: dict[str, Any], chatter: dict[str, list[float]], label: str) -> list[Claim]:
    laws = _laws(doc)
    out: list[Claim] = []
    sc = f"exp1 ({label})"
    peak = {k: m["hover"]["max_abs_m"] for k, m in laws.items()}
    ok = None if not _have(peak) else all(v <= BOUND_M for v in peak.values())
    out.append(Claim(sc, "every law keeps a bounded hover error under the gust",
                     f"max |e| over the window ≤ {BOUND_M:g} m for every law", ok,
                     ", ".join(f"{k} {_g(v)} m" for k, v in peak.items())))
    rms = {k: m["hover"]["rms_3d_m"] for k, m in laws.items()}
    ok = None if not _have(rms) else rms["astrl"] < min(rms["tsta"], rms["csmc"])
    out.append(Claim(sc, "ASTRL stays closest to the objective", "ASTRL's rms_3d_m the lowest of the three", ok,
                     ", ".join(f"{k} {_g(v)} m" for k, v in rms.items())))
    z = {k: m["hover"]["mean_abs_m"][2] for k, m in laws.items()}
    if _have(z) and _have(peak):
        ok = (peak["csmc"] <= BOUND_M and z["csmc"] >= Z_MIN_M
              and z["csmc"] >= Z_FACTOR * max(z["tsta"], z["astrl"]))
    else:
        ok = None
    lost = f"; CSMC is not holding the point (max |e| {_g(peak['csmc'])} m)" if ok is False and peak.get(
        "csmc", 0.0) > BOUND_M else ""
    out.append(Claim(sc, "CSMC keeps a steady z error",
                     f"CSMC holds the point (max |e| ≤ {BOUND_M:g} m) with a mean |e_z| ≥ {1000 * Z_MIN_M:g} mm and "
                     f"≥ {Z_FACTOR:g} × TSTA's and ASTRL's", ok,
                     ", ".join(f"{k} {_g(1000 * v)} mm" for k, v in z.items()) + lost))
    out.append(_chatter_claim(sc, {k: chatter.get(k) for k in laws}))  # type: ignore[misc]
    return out
