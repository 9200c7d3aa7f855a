"""The onboard autopilot: modes, navigation, missions, failsafes, the control law and its telemetry.

It sees only measured states and produces only rotor commands (the seam of docs/architecture.md, "Hardware in
the loop"); the plant lives in ``sim_vehicle.physics.plant``.
"""
