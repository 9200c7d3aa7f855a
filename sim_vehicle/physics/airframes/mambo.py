"""Parrot Mambo as the paper models it: Table 1, with the physical rotor coefficients of docs/paper.md
§1.5."""

from __future__ import annotations

import math

from sim_vehicle.physics.params import Airframe

RHO_AIR = 1.184  # kg/m^3, Parrot model startVars.m
ROTOR_RADIUS = 0.033  # m
ROTOR_AREA = math.pi * ROTOR_RADIUS**2  # m^2 (3.4212e-3)
CT = 0.0107  # nondimensional thrust coefficient (the paper's "rho1")
CQ = CT * math.sqrt(CT / 2.0)  # nondimensional torque coefficient (the paper's "rho2", 7.8264e-4)
COMMAND_TO_W2 = 13840.8  # (rad/s)^2 per motor command unit, Parrot vehicleVars.m

MAMBO = Airframe(
    name="mambo",
    m=0.0630,  # kg
    g=9.8066,  # m/s^2 (paper; the Parrot model uses 9.81)
    l=0.0624,  # m, centre to rotor
    Ix=0.0583e-3,  # kg m^2
    Iy=0.0717e-3,  # kg m^2
    Iz=0.1000e-3,  # kg m^2
    Jr=0.1021e-6,  # kg m^2, rotor inertia
    r=(0.01, 0.01, 0.01, 0.01, 0.01, 0.01),  # r1..r3 rotational, r4..r6 translational (N s/m)
    b=CT * RHO_AIR * ROTOR_AREA * ROTOR_RADIUS**2,  # N s^2, thrust per omega^2 (4.7200e-8)
    k=CQ * RHO_AIR * ROTOR_AREA * ROTOR_RADIUS**3,  # N m s^2, yaw torque per omega^2 (1.1393e-10)
    omega_min=math.sqrt(10.0 * COMMAND_TO_W2),  # rad/s, motor command 10 (372 rad/s)
    omega_max=math.sqrt(500.0 * COMMAND_TO_W2),  # rad/s, motor command 500 (2631 rad/s)
    rho_air=RHO_AIR,  # kg/m^3
    cd_area=1.0 * 0.18 * 0.04,  # m^2, C_D x (span x height), docs/paper.md §8 [assumption]
)
