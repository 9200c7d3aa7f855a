"""A campaign's specification (what to fly) and its run list: every (law × seed × parameter value) is one run.

Everything here is plain data that pickles to a Dask worker; building the scenario and the gains from it is
deterministic, so a run is the same wherever it is flown.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, replace
from typing import Any

from controllers.errors import ControllerError
from controllers.params import LAW_NAMES, ControlParams, laws_using
from sim_vehicle.errors import SimVehicleError
from sim_vehicle.paper.scenarios import SCENARIOS, Scenario
from sim_vehicle.physics.wind import GustWind
from sim_vehicle.presets import PresetError, load_preset

#: The scenarios a campaign flies (the flight core's; sim1 is a roll-only step, not a flight).
CAMPAIGN_SCENARIOS: tuple[str, ...] = ("exp1", "sim2", "square")
AIRFRAME_NAMES: tuple[str, ...] = ("mambo", "iris")

_PARAM_NAME = re.compile(r"^([a-z_][a-z0-9_]*)(?:\[(\d)\])?$")
_VECTOR_FIELDS = ("c", "k", "k1", "k2", "pid_kp", "pid_ki", "pid_kd", "pid_ilim", "u_min", "u_max")
_SCALAR_FIELDS = ("alpha", "beta", "l_min", "u1_floor", "tilt_max_rad")


class CampaignError(SimVehicleError):
    """A campaign cannot run as specified (bad seeds, law, parameter, preset, scheduler, ...)."""


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign flies.

    Attributes:
        scenario: one of ``CAMPAIGN_SCENARIOS``.
        laws: the laws, as given (``--laws``).
        seeds: ``(A, B)``, the half-open range A <= seed < B.
        preset: a preset name, or the path of a preset file (``sim_vehicle.presets``, README "Preset files");
            None for the scenario's (as ``reproduce``: paper-sim2 for sim2, default for exp1 and square).
        airframe: ``mambo`` or ``iris`` (the Mambo gains rescaled, ``autopilot.params.scale_to_airframe``).
        duration_s: run length, None for the scenario's.
        gust_m_s: (min, max) gust speed in m/s, None for the scenario's.
        params: ((NAME, (V1, V2, ...)), ...): ControlParams fields swept (``--param``), ``NAME`` or ``NAME[i]``.
    """

    scenario: str
    laws: tuple[str, ...]
    seeds: tuple[int, int]
    preset: str | None = None
    airframe: str = "mambo"
    duration_s: float | None = None
    gust_m_s: tuple[float, float] | None = None
    params: tuple[tuple[str, tuple[float, ...]], ...] = ()

    def validate(self) -> CampaignSpec:
        """Check everything before anything flies; raises ``CampaignError`` with one line. Returns self."""
        if self.scenario not in CAMPAIGN_SCENARIOS:
            raise CampaignError(f"unknown scenario {self.scenario!r}; choose from {', '.join(CAMPAIGN_SCENARIOS)}")
        bad = [law for law in self.laws if law not in LAW_NAMES]
        if bad or not self.laws:
            raise CampaignError(f"unknown law {','.join(bad) or '(none)'}; choose from {', '.join(LAW_NAMES)}")
        if len(set(self.laws)) != len(self.laws):
            raise CampaignError(f"a law is given twice in {','.join(self.laws)}")
        a, b = self.seeds
        if not (0 <= a < b):
            raise CampaignError(f"empty seed range {a}:{b}; give A:B with 0 <= A < B (half-open)")
        if self.airframe not in AIRFRAME_NAMES:
            raise CampaignError(f"unknown airframe {self.airframe!r}; choose from {', '.join(AIRFRAME_NAMES)}")
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0.0):
            raise CampaignError(f"duration must be a positive number of seconds, got {self.duration_s}")
        base = self.scenario_obj()  # checks the gust against the scenario
        if self.gust_m_s is not None and not any(isinstance(w, GustWind) for w in base.winds):
            raise CampaignError(f"scenario {self.scenario} has no gust to set (--gust is for exp1)")
        names = [n for n, _ in self.params]
        if len(set(names)) != len(names):
            raise CampaignError(f"a parameter is swept twice: {','.join(names)}")
        for name in names:
            self._check_used(name)
        for law in self.laws:
            for values in self.param_grid():
                self.control_params(law, values)  # every combination must be a valid gain set
        return self

    def _check_used(self, name: str) -> None:
        """A swept field that a law of ``laws`` does not read would give that law identical groups: refused."""
        m = _PARAM_NAME.match(name)
        if m is None or m.group(1) not in _SCALAR_FIELDS + _VECTOR_FIELDS:
            return  # with_param says what is wrong with the name
        users = laws_using(m.group(1))
        unused = [law for law in self.laws if law not in users]
        if unused:
            raise CampaignError(f"parameter {name} is not used by {','.join(unused)} (only {','.join(users)} "
                                f"read {m.group(1)}); sweep it in a campaign of those laws only")

    @property
    def preset_name(self) -> str:
        return self.preset if self.preset is not None else SCENARIOS[self.scenario]().preset

    @property
    def seed_list(self) -> range:
        return range(*self.seeds)

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.params)

    def param_grid(self) -> list[tuple[float, ...]]:
        """Every combination of the swept values (one empty tuple when nothing is swept)."""
        return list(itertools.product(*(v for _, v in self.params)))

    def runs(self) -> list[Run]:
        """The run list: law-major, then parameter values, then seed."""
        return [Run(law, values, seed) for law in self.laws for values in self.param_grid()
                for seed in self.seed_list]

    def scenario_obj(self) -> Scenario:
        """The scenario with the airframe and the gust range applied."""
        from sim_vehicle.physics.airframes import AIRFRAMES

        sc = SCENARIOS[self.scenario]()
        if self.airframe != "mambo":
            sc = replace(sc, plant=replace(sc.plant, airframe=AIRFRAMES[self.airframe]))
        if self.gust_m_s is not None:
            lo, hi = self.gust_m_s
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
                raise CampaignError(f"gust must be MIN:MAX m/s with 0 <= MIN <= MAX, got {lo}:{hi}")
            sc = replace(sc, winds=tuple(replace(w, speed_min_m_s=lo, speed_max_m_s=hi)
                                         if isinstance(w, GustWind) else w for w in sc.winds))
        return sc

    def base_params(self, law: str) -> ControlParams:
        """The preset's gains for ``law`` on the airframe (before any ``--param``)."""
        from sim_vehicle.autopilot.params import scale_to_airframe
        from sim_vehicle.physics.airframes import AIRFRAMES

        try:
            p = load_preset(self.preset_name, law)
        except PresetError as exc:
            raise CampaignError(str(exc)) from None
        return p if self.airframe == "mambo" else scale_to_airframe(p, AIRFRAMES[self.airframe])

    def control_params(self, law: str, values: tuple[float, ...]) -> ControlParams:
        """The gains of one run: the preset's for ``law`` with the swept values set."""
        p = self.base_params(law)
        for (name, _), v in zip(self.params, values, strict=True):
            p = with_param(p, name, v)
        return p


@dataclass(frozen=True)
class Run:
    """One run: a law, the swept parameter values (in ``CampaignSpec.params`` order) and a seed."""

    law: str
    values: tuple[float, ...]
    seed: int


def with_param(p: ControlParams, name: str, value: float) -> ControlParams:
    """``p`` with the field ``name`` (``k1`` = all six, ``k1[2]`` = one entry) set to ``value``."""
    m = _PARAM_NAME.match(name)
    if m is None:
        raise CampaignError(f"bad parameter name {name!r}; give NAME or NAME[i], e.g. alpha or k1[2]")
    field_name, index = m.group(1), m.group(2)
    if field_name in _SCALAR_FIELDS and index is None:
        new: Any = float(value)
    elif field_name in _VECTOR_FIELDS:
        old = tuple(getattr(p, field_name))
        if index is None:
            new = (float(value),) * len(old)
        elif int(index) < len(old):
            new = tuple(float(value) if i == int(index) else x for i, x in enumerate(old))
        else:
            raise CampaignError(f"parameter {name}: {field_name} has {len(old)} entries (0..{len(old) - 1})")
    else:
        raise CampaignError(f"unknown parameter {name!r}; choose from {', '.join(_SCALAR_FIELDS)} "
                            f"or NAME / NAME[i] of {', '.join(_VECTOR_FIELDS)}")
    try:
        return replace(p, **{field_name: new})
    except ControllerError as exc:
        raise CampaignError(f"parameter {name}={value}: {exc}") from None
