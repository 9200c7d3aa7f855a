"""Frames at the MAVLink edge: round trips, and the Euler map checked against rotation matrices."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from link.frames import (
    DEFAULT_HOME,
    PLANE_M,
    enu_to_geodetic,
    enu_to_geodetic_near,
    enu_to_ned,
    euler_enu_to_ned,
    euler_ned_to_enu,
    flu_to_frd,
    geodetic_to_enu,
    ned_to_enu,
    quaternion_from_euler,
    rotation_zyx,
    yaw_enu_to_ned,
)

vec = st.tuples(*(st.floats(-1e4, 1e4) for _ in range(3)))
angle = st.floats(-math.pi, math.pi)
tilt = st.floats(-1.5, 1.5)
T = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # ENU <-> NED
F = np.diag([1.0, -1.0, -1.0])  # FLU <-> FRD


@given(vec)
def test_enu_ned_round_trip(v: tuple[float, float, float]) -> None:
    np.testing.assert_array_equal(ned_to_enu(enu_to_ned(np.array(v))), np.array(v))
    np.testing.assert_array_equal(flu_to_frd(flu_to_frd(np.array(v))), np.array(v))


def test_known_vectors() -> None:
    np.testing.assert_array_equal(enu_to_ned(np.array([1.0, 2.0, 3.0])), [2.0, 1.0, -3.0])
    np.testing.assert_array_equal(flu_to_frd(np.array([1.0, 2.0, 3.0])), [1.0, -2.0, -3.0])
    assert yaw_enu_to_ned(0.0) == pytest.approx(math.pi / 2)  # facing east = heading 90°
    assert yaw_enu_to_ned(math.pi / 2) == pytest.approx(0.0)  # facing north = heading 0°


@given(tilt, tilt, angle)
def test_euler_map_matches_the_rotation(roll: float, pitch: float, yaw: float) -> None:
    r, p, y = euler_enu_to_ned(roll, pitch, yaw)
    np.testing.assert_allclose(rotation_zyx(r, p, y), T @ rotation_zyx(roll, pitch, yaw) @ F, atol=1e-12)
    back = euler_ned_to_enu(r, p, y)
    np.testing.assert_allclose(back[:2], (roll, pitch), atol=1e-12)
    assert math.remainder(back[2] - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


@given(tilt, tilt, angle)
def test_quaternion_matches_the_rotation(roll: float, pitch: float, yaw: float) -> None:
    w, x, y, z = quaternion_from_euler(roll, pitch, yaw)
    q = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    np.testing.assert_allclose(q, rotation_zyx(roll, pitch, yaw), atol=1e-12)
    assert w * w + x * x + y * y + z * z == pytest.approx(1.0)


@given(st.floats(-5000, 5000), st.floats(-5000, 5000), st.floats(-100, 500))
def test_geodetic_round_trip(e: float, n: float, u: float) -> None:
    lat, lon, alt = enu_to_geodetic(np.array([e, n, u]), DEFAULT_HOME)
    np.testing.assert_allclose(geodetic_to_enu(lat, lon, alt, DEFAULT_HOME), [e, n, u], atol=1e-6)


def test_geodetic_known_offsets() -> None:
    lat, lon, alt = enu_to_geodetic(np.array([0.0, 111.0, 0.0]), DEFAULT_HOME)  # ~0.001° north
    assert lat - DEFAULT_HOME[0] == pytest.approx(111.0 / 110_950.0, rel=2e-3)
    assert lon == pytest.approx(DEFAULT_HOME[1], abs=1e-9) and alt == pytest.approx(DEFAULT_HOME[2], abs=1e-3)


@given(st.floats(-199.9, 199.9), st.floats(-199.9, 199.9), st.floats(-10, 150))
def test_geodetic_near_home_is_the_tangent_plane_within_7_mm(e: float, n: float, u: float) -> None:
    """The vehicles' fast path: within PLANE_M of home it is < 7 mm from pymap3d (GLOBAL_POSITION_INT's
    resolution, 1e-7°, is ~1 cm), and it inverts to the same ENU through pymap3d to that tolerance."""
    near = enu_to_geodetic_near(np.array([e, n, u]), DEFAULT_HOME)
    np.testing.assert_allclose(geodetic_to_enu(*near, DEFAULT_HOME), [e, n, u], atol=7e-3)


def test_geodetic_near_takes_the_plane_inside_and_pymap3d_beyond() -> None:
    inside = np.array([150.0, -150.0, 30.0])
    near, exact = enu_to_geodetic_near(inside, DEFAULT_HOME), enu_to_geodetic(inside, DEFAULT_HOME)
    assert near != exact  # the plane, not pymap3d
    assert np.max(np.abs(geodetic_to_enu(*near, DEFAULT_HOME) - inside)) < 7e-3
    far = np.array([PLANE_M + 1.0, -3000.0, 20.0])
    assert enu_to_geodetic_near(far, DEFAULT_HOME) == enu_to_geodetic(far, DEFAULT_HOME)
