"""The search space of ``sim-vehicle tune``: per gain group of a law, one multiplier on the start preset's gains.

A group is a set of entries of one ``ControlParams`` field (channel order x, y, z, φ, θ, ψ, docs/paper.md §2):
``c_xy`` scales ``c[0]`` and ``c[1]`` together, ``c_z`` scales ``c[2]``, ``c_att`` scales ``c[3..5]``. Every
multiplier is drawn log-uniformly from ``MULTIPLIER_RANGE``; all of them 1.0 is the start itself. The gains
are Mambo-frame gains, as the named presets (a campaign on ``--airframe iris`` rescales them).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from controllers.params import LAW_NAMES, ControlParams
from sim_vehicle.errors import SimVehicleError

#: Every multiplier lies in [1/4, 4] (log-uniform).
MULTIPLIER_RANGE: tuple[float, float] = (0.25, 4.0)
#: The attitude entries of the sliding slope c (φ, θ, ψ) that ``--same-c`` fixes for CSMC.
C_ATT = (3, 4, 5)


class TuneError(SimVehicleError):
    """``sim-vehicle tune`` cannot run as asked (bad law, seeds, trials, scenario, ``--same-c``, ...)."""


@dataclass(frozen=True)
class Group:
    """One searched multiplier: ``name`` scales ``field[i]`` for every i in ``indices``."""

    name: str
    field: str
    indices: tuple[int, ...]


def _xyz_att(prefix: str, field: str) -> tuple[Group, ...]:
    return (Group(f"{prefix}_xy", field, (0, 1)), Group(f"{prefix}_z", field, (2,)),
            Group(f"{prefix}_att", field, C_ATT))


_C = _xyz_att("c", "c")
_STA = _C + _xyz_att("k1", "k1") + _xyz_att("k2", "k2")
#: The groups per law. PID's integral gains on the attitude are 0 in every preset (a multiplier cannot move
#: them), so they are not searched; PID does not use c.
GROUPS: dict[str, tuple[Group, ...]] = {
    "csmc": _C + _xyz_att("k", "k"),
    "tsta": _STA,
    "astrl": _STA,
    "pid": _xyz_att("kp", "pid_kp") + (Group("ki_xy", "pid_ki", (0, 1)), Group("ki_z", "pid_ki", (2,)))
    + _xyz_att("kd", "pid_kd"),
}
assert set(GROUPS) == set(LAW_NAMES)


def search_groups(law: str, *, same_c: bool = False) -> tuple[Group, ...]:
    """The groups searched for ``law``; ``same_c`` (CSMC only) leaves ``c_att`` out."""
    if law not in GROUPS:
        raise TuneError(f"unknown law {law!r}; choose from {', '.join(LAW_NAMES)}")
    if same_c and law != "csmc":
        raise TuneError(f"--same-c is for csmc only (it fixes CSMC's attitude slope c to ASTRL's), not {law}")
    return tuple(g for g in GROUPS[law] if not (same_c and g.name == "c_att"))


def with_same_c(csmc: ControlParams, astrl: ControlParams) -> ControlParams:
    """CSMC's gains with the attitude slopes ``c[3..5]`` set to ASTRL's (the paper's one c for all laws)."""
    c = tuple(astrl.c[i] if i in C_ATT else v for i, v in enumerate(csmc.c))
    return replace(csmc, c=c)


def apply_multipliers(base: ControlParams, groups: tuple[Group, ...], multipliers: Mapping[str, float]
                      ) -> ControlParams:
    """``base`` with every group's entries multiplied by its multiplier. ``ControlParams`` validates the
    result (raises ``ControllerParamError`` for a gain set it rejects)."""
    changes: dict[str, list[float]] = {}
    for g in groups:
        values = changes.setdefault(g.field, list(getattr(base, g.field)))
        for i in g.indices:
            values[i] = values[i] * float(multipliers[g.name])
    new: dict[str, Any] = {name: tuple(v) for name, v in changes.items()}
    return replace(base, **new)
