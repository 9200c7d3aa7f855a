"""Frames and units at the MAVLink edge: ENU/FLU (inside) <-> NED/FRD (on the wire), local <-> geodetic.

Inside the simulator and controllers: world ENU (x east, y north, z up), body FLU, ZYX Euler angles
with yaw counter-clockwise from east. On the wire: NED, FRD, yaw clockwise from north. With
R_NED = T·R_ENU·F (T swaps x/y and flips z, F = diag(1, −1, −1) turns FLU into FRD), the ZYX angles
map as (φ, θ, ψ)_NED = (φ, −θ, π/2 − ψ); the tests check this against the rotation matrices.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pymap3d

#: Default home (docs/architecture.md): 37.2939 N, 126.9754 E, 60 m above the WGS-84 ellipsoid (AMSL in
# MAVLink terms).
DEFAULT_HOME = (37.2939, 126.9754, 60.0)


def enu_to_ned(v_enu: np.ndarray) -> np.ndarray:
    """(e, n, u) -> (n, e, d); works on shape (3,) or (..., 3)."""
    v = np.asarray(v_enu, dtype=float)
    if v.shape == (3,):  # the hot path (every telemetry and HIL message): no np.stack
        return np.array((v[1], v[0], -v[2]))
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def ned_to_enu(v_ned: np.ndarray) -> np.ndarray:
    """(n, e, d) -> (e, n, u); its own inverse's inverse."""
    v = np.asarray(v_ned, dtype=float)
    if v.shape == (3,):
        return np.array((v[1], v[0], -v[2]))
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def flu_to_frd(v_flu: np.ndarray) -> np.ndarray:
    """Body vectors (forward, left, up) -> (forward, right, down); also body rates (p, q, r)."""
    v = np.asarray(v_flu, dtype=float)
    if v.shape == (3,):
        return np.array((v[0], -v[1], -v[2]))
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


frd_to_flu = flu_to_frd  # the map is its own inverse


def wrap_pi(a: float) -> float:
    """Angle into (−π, π]."""
    b = math.remainder(a, 2.0 * math.pi)
    return math.pi if b == -math.pi else b


def yaw_enu_to_ned(yaw_enu_rad: float) -> float:
    """Yaw counter-clockwise from east -> yaw clockwise from north, in (−π, π]."""
    return wrap_pi(math.pi / 2.0 - yaw_enu_rad)


yaw_ned_to_enu = yaw_enu_to_ned  # the map is its own inverse


def euler_enu_to_ned(roll_rad: float, pitch_rad: float, yaw_enu_rad: float) -> tuple[float, float, float]:
    """ZYX Euler angles of body FLU in ENU -> of body FRD in NED: (φ, −θ, π/2 − ψ)."""
    return roll_rad, -pitch_rad, yaw_enu_to_ned(yaw_enu_rad)


def euler_ned_to_enu(roll_rad: float, pitch_rad: float, yaw_ned_rad: float) -> tuple[float, float, float]:
    """Inverse of :func:`euler_enu_to_ned`."""
    return roll_rad, -pitch_rad, yaw_ned_to_enu(yaw_ned_rad)


def rotation_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll), body -> world, shape (3, 3)."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the ZYX rotation, as MAVLink's ATTITUDE_QUATERNION carries it (FRD in NED)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def enu_to_geodetic(pos_enu_m: np.ndarray,
                    home: tuple[float, float, float] = DEFAULT_HOME) -> tuple[float, float, float]:
    """Local ENU metres around home -> (lat deg, lon deg, alt m)."""
    e, n, u = (float(v) for v in pos_enu_m)
    lat, lon, alt = pymap3d.enu2geodetic(e, n, u, *home)
    return float(lat), float(lon), float(alt)


#: m: within this of home, ``enu_to_geodetic_near`` uses the tangent plane (``LocalFrame``).
PLANE_M = 200.0


def enu_to_geodetic_near(pos_enu_m: np.ndarray,
                         home: tuple[float, float, float] = DEFAULT_HOME) -> tuple[float, float, float]:
    """``enu_to_geodetic`` for the vehicles' telemetry: the tangent plane within ``PLANE_M`` of home (< 7 mm
    off pymap3d there, below GLOBAL_POSITION_INT's 1e-7° ≈ 1 cm; ~100x faster: the vehicle and the bridge
    convert 20-200 times a second), pymap3d beyond."""
    e, n, u = float(pos_enu_m[0]), float(pos_enu_m[1]), float(pos_enu_m[2])
    if abs(e) < PLANE_M and abs(n) < PLANE_M:
        return _plane(tuple(home)).to_geodetic(e, n, u)
    return enu_to_geodetic(pos_enu_m, home)


def geodetic_to_enu(lat_deg: float, lon_deg: float, alt_m: float,
                    home: tuple[float, float, float] = DEFAULT_HOME) -> np.ndarray:
    """(lat, lon, alt) -> local ENU metres around home, shape (3,)."""
    e, n, u = pymap3d.geodetic2enu(lat_deg, lon_deg, alt_m, *home)
    return np.array([float(e), float(n), float(u)])


class LocalFrame:
    """Geodetic ↔ local ENU around an origin, linearised once (the tangent plane; < 2 mm off at 100 m)."""

    def __init__(self, origin: tuple[float, float, float]) -> None:
        self.origin = origin
        lat0, lon0, alt0 = origin
        d = 1e-4
        e1, n1, _ = pymap3d.geodetic2enu(lat0 + d, lon0, alt0, lat0, lon0, alt0)
        e2, n2, _ = pymap3d.geodetic2enu(lat0, lon0 + d, alt0, lat0, lon0, alt0)
        self.n_per_deg_lat = float(n1) / d
        self.e_per_deg_lon = float(e2) / d
        self.e_per_deg_lat = float(e1) / d  # ~0: kept for completeness
        self.n_per_deg_lon = float(n2) / d

    def to_geodetic(self, e_m: float, n_m: float, u_m: float) -> tuple[float, float, float]:
        """Inverse of :meth:`to_enu` (the same tangent plane)."""
        det = self.e_per_deg_lon * self.n_per_deg_lat - self.e_per_deg_lat * self.n_per_deg_lon
        dlon = (e_m * self.n_per_deg_lat - n_m * self.e_per_deg_lat) / det
        dlat = (n_m * self.e_per_deg_lon - e_m * self.n_per_deg_lon) / det
        return self.origin[0] + dlat, self.origin[1] + dlon, self.origin[2] + u_m

    def to_enu(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        dlat, dlon = lat_deg - self.origin[0], lon_deg - self.origin[1]
        return (self.e_per_deg_lon * dlon + self.e_per_deg_lat * dlat,
                self.n_per_deg_lat * dlat + self.n_per_deg_lon * dlon, alt_m - self.origin[2])


@functools.lru_cache(maxsize=8)
def _plane(home: tuple[float, float, float]) -> LocalFrame:
    return LocalFrame(home)
