"""Hardware in the loop over PX4's simulator MAVLink API (docs/hil.md), both sides of the seam.

``simulator`` (``sim-vehicle hil``): our plant and sensor models as the simulator side — ``bridge`` (sans-IO
lockstep core), ``messages`` (the HIL messages), ``runner`` (asyncio links, pacing), ``cli``.
``fc`` (``sim-vehicle autopilot``): our autopilot as a PX4-style HIL client — ``remote_plant`` (HIL state in,
command out), ``client`` (sans-IO, around the one ``Vehicle``), ``runner``, ``cli``.
``motors`` (PX4's quad-X actuator order ↔ our rotor order) is the one fact both sides share.
"""
