"""The plant: equations of motion, mixer, ODE3, the compiled closed-loop kernel, airframes, wind and sensors.

``loop`` holds the one controller-to-rotor step that the kernel's sampled loop (the paper's runs) and the
vehicle's autopilot and plant share; ``wind`` the one set of wind models, drawn at once by the scenarios and
period by period by the online plant (``plant.PlantSim``). Pure numerics: no I/O, no clock, randomness
from injected generators.
"""
