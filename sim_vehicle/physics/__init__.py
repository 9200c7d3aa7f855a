"""The plant: equations of motion, mixer, ODE3, the compiled closed-loop kernel, airframes, wind and sensors.

Pure numerics: no I/O, no clock, randomness from injected generators.
"""
