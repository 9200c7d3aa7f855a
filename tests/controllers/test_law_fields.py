"""``FIELD_LAWS`` / ``MODEL_FIELD_LAWS`` against the code: a field a law reads changes its output for some state,
a field it does not read changes nothing, bit for bit."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from controllers import ControlParams, control_step
from controllers.interface import REF_ATT_MODE, REF_PITCH, REF_ROLL, REF_SIZE, X_SIZE
from controllers.params import FIELD_LAWS, LAW_NAMES, MODEL_FIELD_LAWS, PlantModel, laws_using
from controllers.presets import preset


def _states(n: int = 60) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Random states, integrators and references from near the set-point to far off it (so that every limit
    binds for some, and none for others); half in attitude set-point mode."""
    rng = np.random.default_rng(7)
    out = []
    for i in range(n):
        s = 10.0 ** rng.uniform(-3, 0.5)
        x = rng.normal(0.0, 1.0, X_SIZE) * s
        x[3:6] *= 0.3
        ref = rng.normal(0.0, 1.0, REF_SIZE) * s
        ref[REF_ATT_MODE] = float(i % 2)
        ref[REF_ROLL], ref[REF_PITCH] = rng.normal(0.0, 0.5, 2)
        out.append((x, rng.normal(0.0, 1.0, 6) * s, ref))
    return out


STATES = _states()


def _outputs(p: ControlParams) -> list[np.ndarray]:
    return [np.concatenate(control_step(0.0, x, w, ref, p)) for x, w, ref in STATES]


def _changed(a: ControlParams, b: ControlParams) -> bool:
    return any(not np.array_equal(u, v) for u, v in zip(_outputs(a), _outputs(b), strict=True))


def _scaled(v: tuple[float, ...], f: float) -> tuple[float, ...]:
    return tuple(x * f for x in v)


def _perturbed(p: ControlParams, name: str) -> ControlParams:
    """``p`` with field ``name`` set to another valid value that binds for some of ``STATES``."""
    new: dict[str, Any] = {
        "c": _scaled(p.c, 1.7), "k": _scaled(p.k, 1.7), "k1": _scaled(p.k1, 1.7), "k2": _scaled(p.k2, 1.7),
        "alpha": 0.3 if p.alpha != 0.3 else 0.6, "beta": p.beta * 2.0, "l_min": 0.95,
        "frame": tuple("actuator" if f == "accel" else "accel" for f in p.frame),
        "u_min": (0.1, -0.01, -0.01, -0.001), "u_max": (0.5, 0.01, 0.01, 0.001),
        "u1_floor": 5.0, "tilt_max_rad": 0.02, "degrees": not p.degrees, "model": replace(p.model, m=p.model.m * 1.3),
        "pid_kp": _scaled(p.pid_kp, 1.7), "pid_ki": _scaled(p.pid_ki, 1.7), "pid_kd": _scaled(p.pid_kd, 1.7),
        "pid_ilim": _scaled(p.pid_ilim, 0.3),
    }
    return replace(p, **{name: new[name]})


def _model_perturbed(m: PlantModel, name: str) -> PlantModel:
    if name == "drag":
        return replace(m, drag="linear" if m.drag != "linear" else "none")
    if name == "r":
        return replace(m, r=tuple(3.0 * v + 0.01 for v in m.r))
    return replace(m, **{name: getattr(m, name) * 1.3})


@pytest.mark.parametrize("law", LAW_NAMES)
@pytest.mark.parametrize("name", [n for n in FIELD_LAWS if n != "law"])
def test_a_law_reads_exactly_the_fields_the_table_gives(law: str, name: str) -> None:
    base = preset("default", law)
    assert _changed(base, _perturbed(base, name)) == (law in laws_using(name))


@pytest.mark.parametrize("law", LAW_NAMES)
@pytest.mark.parametrize("name", list(MODEL_FIELD_LAWS))
def test_a_law_reads_exactly_the_model_fields_the_table_gives(law: str, name: str) -> None:
    base = preset("default", law)
    other = replace(base, model=_model_perturbed(base.model, name))
    assert _changed(base, other) == (law in MODEL_FIELD_LAWS[name])


def test_every_field_is_in_the_table_and_an_unknown_name_is_not() -> None:
    assert set(FIELD_LAWS["law"]) == set(LAW_NAMES)
    with pytest.raises(KeyError):
        laws_using("gain")
