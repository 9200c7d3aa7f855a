"""The simulator side of PX4's simulator API: our plant as what PX4 SITL or a board flies (``sim-vehicle hil``)."""
