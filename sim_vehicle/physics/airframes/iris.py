"""3DR Iris as Gazebo's PX4 model has it (``iris.sdf``), so that PX4's airframe 10016 flies with stock gains.

Quad-X with unequal arms: rotors at x = ±0.13 m, y = ±0.22 m (body FLU), so the roll arm ``l`` is 0.22 m and
the pitch arm ``l_pitch`` 0.13 m. Thrust per rotor = b·ω², yaw reaction torque = k·ω² with k = moment
constant × b (Gazebo's ``motorConstant`` and ``momentConstant``). The aerodynamic drag terms are ours:
Gazebo's rotor drag (``rotorDragCoefficient`` 8.06428e-5 N·s/m per rad/s of rotor speed, × 4 rotors at the
hover speed of ~790 rad/s) gives the translational r4..r6 ≈ 0.25 N·s/m [assumption].
"""

from __future__ import annotations

from sim_vehicle.physics.params import Airframe

MOTOR_CONSTANT = 5.84e-6  # N/(rad/s)^2, thrust per squared rotor speed
MOMENT_CONSTANT = 0.06  # m, yaw torque per unit thrust
RHO_AIR = 1.225  # kg/m^3, ISA sea level

IRIS = Airframe(
    name="iris",
    m=1.5,  # kg
    g=9.80665,  # m/s^2
    l=0.22,  # m, roll moment arm (|y| of each rotor)
    l_pitch=0.13,  # m, pitch moment arm (|x| of each rotor)
    Ix=0.029125,  # kg m^2
    Iy=0.029125,  # kg m^2
    Iz=0.055225,  # kg m^2
    Jr=2.74e-4,  # kg m^2, rotor inertia about its axis (Gazebo iris rotor link izz) [assumption: from memory]
    r=(0.01, 0.01, 0.01, 0.25, 0.25, 0.25),  # r1..r3 rotational (N m s^2), r4..r6 translational (N s/m)
    b=MOTOR_CONSTANT,  # N s^2, thrust per omega^2
    k=MOMENT_CONSTANT * MOTOR_CONSTANT,  # N m s^2, yaw torque per omega^2 (3.504e-7)
    omega_min=0.0,  # rad/s, Gazebo's motor model has no idle floor
    omega_max=1100.0,  # rad/s
    rho_air=RHO_AIR,  # kg/m^3
    cd_area=1.0 * 0.55 * 0.1,  # m^2, C_D x (span x height) [assumption]
)
