"""Hardware in the loop over PX4's simulator MAVLink API.

The simulator side (``sim-vehicle hil``): ``sensors`` (pure sensor models), ``motors`` (HIL_ACTUATOR_CONTROLS →
rotor speeds), ``messages`` (the HIL messages), ``bridge`` (the sans-IO lockstep core), ``bridge_io`` (asyncio
links, pacing), ``cli``. The flight-controller side (``sim-vehicle autopilot``, our autopilot on its own):
``remote_plant`` (the seam's remote side: HIL state in, command out), ``estimator`` (attitude and position
without ground truth), ``hil_client`` (sans-IO PX4-style HIL client around the one ``Vehicle``),
``autopilot_io`` (asyncio links), ``autopilot_cli``.
"""
