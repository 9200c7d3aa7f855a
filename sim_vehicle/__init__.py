"""The simulated quadrotor: plant (Eq. 1, Table 1), mixer, ODE3, wind and sensors, scenarios, kernel."""
