"""Model variants of Simulation I: what plant or loop could give the paper's Table 3 (docs/paper.md §12).

``eq1`` is Eq. 1 with exact cancellation, flown by the compiled kernel exactly as ``reproduce sim1`` flies it.
Every other variant changes one thing and is flown by ``roll_loop`` below: the project's own law
(``controllers.law.control``), the project's own plant (``physics.dynamics.plant_deriv``, roll DOF only) and
the project's ODE3 tableau (``physics.integrator``), closed here so that a rotor-speed lag, a sampled law or a
law without its equivalent control can sit in the loop. ``roll_loop`` with no change reproduces the kernel's
``eq1`` run (tests/sim_vehicle/test_sim1_models.py). Each variant's parameter and its source are in
``VARIANTS``; nothing is fitted to Table 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from controllers.law import control
from controllers.params import (
    D_ATT,
    D_E,
    D_EDOT,
    D_L,
    D_SIGMA,
    D_SIZE,
    FRAME_ACCEL,
    P_ALPHA,
    P_ATT_SCALE,
    P_BETA,
    P_FRAME,
    P_IX,
    P_K,
    P_K1,
    P_K2,
    P_L,
    P_LAW,
    P_LMIN,
    P_UMAX,
    P_UMIN,
    ControlParams,
)
from controllers.smc import reaching_law
from sim_vehicle.errors import SimParamError
from sim_vehicle.paper.scenarios import Scenario
from sim_vehicle.paper.simulate import Trajectory, plant_for, simulate
from sim_vehicle.physics.dynamics import plant_deriv
from sim_vehicle.physics.integrator import C2, C3, combine, stage_point
from sim_vehicle.physics.mixer import mix, unmix
from sim_vehicle.physics.params import Q_B, Q_DRAG, Q_IX, Q_K, Q_L, Q_R

DEG = 180.0 / math.pi
#: φ beyond this (rad) counts as diverged: the run stops and its figures are null.
DIVERGED_RAD = 100.0


@dataclass(frozen=True)
class Variant:
    """One hypothesis: what it changes, its parameter (None: it has none), the default and its source."""

    summary: str
    param: str | None = None
    unit: str = ""
    default: float | None = None
    source: str = ""


VARIANTS: dict[str, Variant] = {
    "eq1": Variant("Eq. 1 with exact cancellation (today's sim1; the compiled kernel)"),
    "no-cancel": Variant("the law's model has no rotational drag (D = none), so it cancels none; the plant keeps "
                         "Table 1's signed-square r1·φ̇|φ̇|", source="Table 1 (r1 = 0.01) in the plant only"),
    "plant-nodrag": Variant("the plant has no rotational drag (as the Parrot airframe), while the law's model keeps "
                            "Table 1's r1·φ̇|φ̇|", source="docs/paper.md §9 #6"),
    "lag": Variant("first-order lag on each rotor speed, ω̇ = (ω_cmd − ω)/τ, thrust b·ω² from the lagged speeds; "
                   "start at hover", "tau", "s", 0.02,
                   "assumption: the paper and Table 1 give no motor time constant; 0.02 s is the order of small "
                   "brushed motors; swept in docs/paper.md §12"),
    "rad": Variant("the controller in radians with Table 2's gains (errors, σ and gains in rad)",
                   source="docs/paper.md §10.3 (the other reading of the units)"),
    "deg-input": Variant("the controller's U2 left in degree units (not multiplied by π/180) and applied to the SI "
                         "plant: 180/π times the commanded roll moment", source="docs/paper.md §5 (degree mode)"),
    "deg-plant": Variant("the plant integrated in degrees: its drag r1·D(φ̇) evaluated on deg/s (180/π times the SI "
                         "drag), the controller cancelling the SI drag", source="docs/paper.md §5 (degree mode)"),
    "sampled": Variant("the law sampled every T and held (zero-order hold), w += T·ẇ, plant ODE3 at T",
                       "period", "s", 0.01, "the paper's h = 0.01 s (docs/paper.md §4); the Parrot FCS runs "
                       "at 0.005 s (docs/paper.md §0, S)"),
    "step": Variant("continuous evaluation with ODE3 step H instead of 0.01 s", "h", "s", 0.001,
                    "a 10x finer step than the paper's: does the step matter"),
    "sat": Variant("U2 limited to ±U (the controller clips)", "u2_max", "N", 0.2,
                   "Simulation II's limit (Table 4 section), the only roll limit the paper states"),
    "x-arm": Variant("the plant's roll arm is l·√2/2 (X-frame Parrot mixer), the controller assumes l",
                     source="docs/paper.md §9 #9"),
    "inertia": Variant("the plant's Ix is K times the controller's", "k", "", 2.0,
                       "no source: a sweep (docs/paper.md §12)"),
    "no-eq": Variant("the law without its equivalent control: U2 = −G⁻¹·R(σ) only (no −c·ė term, no drag "
                     "cancellation)", source="docs/paper.md §2.2 (U = U_eq + U_rl)"),
}


@dataclass(frozen=True)
class ModelSpec:
    """One variant, or several combined with ``+``: (name, parameter value or None) per part."""

    parts: tuple[tuple[str, float | None], ...]

    @property
    def name(self) -> str:
        return "+".join(n for n, _ in self.parts)

    @property
    def label(self) -> str:
        return "+".join(n if v is None else f"{n}={v:g}" for n, v in self.parts)


def spec(name: str, value: float | None = None) -> ModelSpec:
    """A single variant, at its default parameter unless ``value`` is given."""
    return ModelSpec(((name, VARIANTS[name].default if value is None else value),))


#: Variants that cannot be combined with each other (both set the step and the evaluation).
_EXCLUSIVE = {"sampled", "step"}


def _part(item: str) -> tuple[str, float | None]:
    name, _, val = item.partition("=")
    v = VARIANTS.get(name)
    if v is None:
        raise SimParamError(f"unknown model {name!r}; choose from {', '.join(VARIANTS)}")
    if not val:
        return name, v.default
    if v.param is None:
        raise SimParamError(f"model {name!r} takes no value, got {item!r}")
    try:
        x = float(val)
    except ValueError:
        raise SimParamError(f"model {name}: {v.param} must be a number, got {val!r}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise SimParamError(f"model {name}: {v.param} must be > 0, got {val}")
    return name, x


def parse_models(text: str) -> tuple[ModelSpec, ...]:
    """``NAME[=V][+NAME[=V]...][,...]`` → specs (``,`` separates models, ``+`` combines variants in one).
    Raises SimParamError naming what is wrong."""
    out: list[ModelSpec] = []
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        parts = tuple(_part(p.strip()) for p in item.split("+"))
        names = [n for n, _ in parts]
        if len(parts) > 1 and "eq1" in names:
            raise SimParamError(f"eq1 is the base model and cannot be combined: {item!r}")
        if len(set(names)) < len(names) or len(_EXCLUSIVE & set(names)) > 1:
            raise SimParamError(f"model {item!r} names a variant twice or both sampled and step")
        out.append(ModelSpec(parts))
    if not out:
        raise SimParamError(f"no model given; choose from {', '.join(VARIANTS)}")
    return tuple(out)


@dataclass(frozen=True)
class LoopSetup:
    """What ``roll_loop`` flies: the law's vector, the plant's vector, and the loop's options."""

    p: np.ndarray
    q: np.ndarray
    h_s: float
    tau_s: float = 0.0  # rotor-speed lag, 0: none
    sampled: bool = False
    no_eq: bool = False


def setup_for(model: ModelSpec, scenario: Scenario, params: ControlParams) -> LoopSetup:
    """The law and plant vectors of a model (everything its parts do not name stays as in ``eq1``)."""
    parts = dict(model.parts)
    ctrl = params
    if "no-cancel" in parts:
        ctrl = replace(ctrl, model=replace(ctrl.model, drag="none"))
    if "rad" in parts:
        ctrl = replace(ctrl, degrees=False)
    p = ctrl.vector()
    q = plant_for(scenario, params).vector()  # the plant keeps the preset's drag form unless named below
    h, tau = scenario.h_s, 0.0
    for n, x in model.parts:
        val = float(x) if x is not None else 0.0
        if n == "plant-nodrag":
            q[Q_DRAG] = 3.0  # DRAG_NONE
        elif n == "deg-input":
            q[Q_L] *= DEG
        elif n == "deg-plant":
            q[Q_R] *= DEG  # D(s·v)/s = s·D(v) for the signed square
        elif n == "x-arm":
            q[Q_L] *= math.sqrt(0.5)
        elif n == "inertia":
            q[Q_IX] *= val
        elif n == "sat":
            p[P_UMIN + 1], p[P_UMAX + 1] = -val, val
        elif n == "lag":
            tau = val
        elif n in ("sampled", "step"):
            h = val
    return LoopSetup(p=p, q=q, h_s=h, tau_s=tau, sampled="sampled" in parts, no_eq="no-eq" in parts)


class _Loop:
    """The closed roll loop of one run: y = [x (12), w (6), ω (4)]; the outputs of the last evaluation."""

    def __init__(self, s: LoopSetup) -> None:
        self.s = s
        self.u = np.zeros(4)
        self.u_act = np.zeros(4)
        self.wdot = np.zeros(6)
        self.diag = np.zeros(D_SIZE)
        self.dx = np.zeros(12)
        self.w_sq = np.zeros(4)
        self.zero3 = np.zeros(3)

    def law(self, t: float, y: np.ndarray, ref: np.ndarray) -> None:
        p = self.s.p
        control(t, y[:12], y[12:18], ref, p, self.u, self.wdot, self.diag)
        if self.s.no_eq:  # the reaching term alone: U2 = −(Ix/l)·R(σ)/s ("accel" frame) or −R ("actuator")
            r, _, _ = reaching_law(int(p[P_LAW]), self.diag[D_SIGMA + 3], y[15], p[P_K + 3], p[P_K1 + 3],
                                   p[P_K2 + 3], p[P_ALPHA], p[P_BETA], p[P_LMIN])
            u2 = -(p[P_IX] / p[P_L]) * r / p[P_ATT_SCALE] if int(p[P_FRAME + 3]) == FRAME_ACCEL else -r
            self.u[1] = min(max(u2, p[P_UMIN + 1]), p[P_UMAX + 1])

    def plant(self, y: np.ndarray, dy: np.ndarray) -> None:
        """dy[:12] of the plant and dy[18:] of the rotors, for the held law output ``self.u``."""
        q = self.s.q
        if self.s.tau_s > 0.0:
            unmix(self.u, q[Q_B], q[Q_K], self.w_sq)
            om = y[18:22]
            mix(om * om, q[Q_B], q[Q_K], self.u_act)
            dy[18:22] = (np.sqrt(np.maximum(self.w_sq, 0.0)) - om) / self.s.tau_s
        else:
            self.u_act[:] = self.u
            dy[18:22] = 0.0
        plant_deriv(y[:12], self.u_act, 0.0, self.zero3, self.zero3, q, self.dx)
        dy[:12] = self.dx

    def deriv(self, t: float, y: np.ndarray, ref: np.ndarray, dy: np.ndarray) -> None:
        self.law(t, y, ref)
        self.plant(y, dy)
        dy[12:18] = self.wdot


def roll_loop(scenario: Scenario, setup: LoopSetup, duration_s: float) -> tuple[Trajectory, float | None]:
    """Fly the roll step with one variant's loop. Returns the trajectory (sampled every h, as the kernel's)
    and the time at which φ left ±DIVERGED_RAD or stopped being finite (None: it did not; the samples from
    there on are NaN)."""
    h = setup.h_s
    n = max(1, int(round(duration_s / h)))
    t = np.arange(n) * h
    refs = [scenario.reference(t + c * h) for c in (0.0, C2, C3)]
    lp = _Loop(setup)
    y = np.zeros(22)
    y[:12] = scenario.x0
    if setup.tau_s > 0.0:  # rotors at the speeds the law commands at t = 0 (hover)
        lp.law(0.0, y, refs[0][0])
        unmix(lp.u, setup.q[Q_B], setup.q[Q_K], lp.w_sq)
        y[18:22] = np.sqrt(np.maximum(lp.w_sq, 0.0))
    xs, us, uas, ws = (np.full((n, k), np.nan) for k in (12, 4, 4, 6))
    diags = np.full((n, D_SIZE), np.nan)
    k1, k2, k3, yt = (np.zeros(22) for _ in range(4))
    diverged: float | None = None
    for i in range(n):
        xs[i], ws[i] = y[:12], y[12:18]
        if setup.sampled:  # law once, held over the step; only the plant and rotors in the stages
            lp.law(t[i], y, refs[0][i])
            wdot = lp.wdot.copy()
            lp.plant(y, k1)
            us[i], uas[i], diags[i] = lp.u, lp.u_act, lp.diag
            stage_point(y, k1, C2, h, 22, yt)
            lp.plant(yt, k2)
            stage_point(y, k2, C3, h, 22, yt)
            lp.plant(yt, k3)
            k1[12:18] = k2[12:18] = k3[12:18] = 0.0
            combine(y, k1, k2, k3, h, 22)
            y[12:18] += h * wdot
        else:
            lp.deriv(t[i], y, refs[0][i], k1)
            us[i], uas[i], diags[i] = lp.u, lp.u_act, lp.diag
            stage_point(y, k1, C2, h, 22, yt)
            lp.deriv(t[i] + C2 * h, yt, refs[1][i], k2)
            stage_point(y, k2, C3, h, 22, yt)
            lp.deriv(t[i] + C3 * h, yt, refs[2][i], k3)
            combine(y, k1, k2, k3, h, 22)
        if not (np.all(np.isfinite(y)) and abs(y[3]) < DIVERGED_RAD):
            diverged = float(t[i] + h)
            break
    tr = Trajectory(t_s=t, x=xs, u=us, u_act=uas, w=ws, sigma=diags[:, D_SIGMA:D_SIGMA + 6],
                    e=diags[:, D_E:D_E + 6], e_dot=diags[:, D_EDOT:D_EDOT + 6], L=diags[:, D_L:D_L + 6],
                    att_d_rad=diags[:, D_ATT:D_ATT + 3], wind_m_s=np.zeros((n, 3)))  # Simulation I has no wind
    return tr, diverged


def simulate_model(model: ModelSpec, scenario: Scenario, params: ControlParams,
                   duration_s: float | None = None) -> tuple[Trajectory, float | None]:
    """One law's Simulation I under one variant: ``eq1`` through the kernel, the others through ``roll_loop``."""
    d = scenario.duration_s if duration_s is None else duration_s
    if model.name == "eq1":
        return simulate(scenario, params, duration_s=d), None
    return roll_loop(scenario, setup_for(model, scenario, params), d)

