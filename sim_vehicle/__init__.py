"""The simulated quadrotor, in four rooms (docs/architecture.md):

* ``physics``   — the plant: Eq. 1 (``dynamics``), the mixer, ODE3, the compiled closed-loop ``kernel``,
  airframes, wind models (``wind``), sensor models (``sensors``) and the online ``plant``;
* ``autopilot`` — the onboard flight code: modes, navigation, missions, failsafes, the control law, and the
  ``estimator`` it uses when no ground truth comes; it sees measured states only;
* ``vehicle``   — the MAVLink software vehicle: the sans-IO composition root (``core``), its telemetry, wind
  control from a ground station and the asyncio ``runner``;
* ``paper``     — the paper's offline reproduction: scenarios, ``simulate``, ``reproduce`` and its figures;

plus ``hil`` (PX4's simulator API: ``hil.simulator`` is our plant as a PX4 simulator, ``hil.fc`` our autopilot as
a PX4-style HIL client), ``cli`` (``sim-vehicle``) and ``precompile`` (numba cache at install time).
"""
