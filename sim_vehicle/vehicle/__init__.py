"""The MAVLink software vehicle: ``core`` (sans-IO composition of plant, autopilot and MAVLink services),
``telemetry`` (message builders), ``wind_control`` (the gust command and ``SIM_WIND_*``), ``runner`` (asyncio I/O),
``seam`` (what the vehicle needs of its plant: ``PlantLike``).
"""

from sim_vehicle.vehicle.core import Vehicle, VehicleConfig

__all__ = ["Vehicle", "VehicleConfig"]
