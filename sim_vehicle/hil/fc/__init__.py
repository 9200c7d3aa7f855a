"""The flight-controller side: our autopilot as a PX4-compatible HIL client (``sim-vehicle autopilot``)."""
