"""The HIL bridge: our plant as the simulator side of PX4's simulator MAVLink API (``sim-vehicle hil``).

``sensors`` (pure sensor models), ``motors`` (HIL_ACTUATOR_CONTROLS → rotor speeds), ``messages`` (the HIL
messages), ``bridge`` (the sans-IO lockstep core), ``bridge_io`` (asyncio links, pacing), ``cli``.
"""
