"""``sim-vehicle autopilot``: our flight controller alone, as a PX4-compatible HIL client (argv is parsed by
``sim_vehicle.cli``)."""

from __future__ import annotations

import argparse
import logging
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from link.signing_session import SigningSession


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``autopilot`` subcommand to the subparsers ``sub``; it runs :func:`run`."""
    from controllers.presets import PRESET_NAMES
    from sim_vehicle.cli import _home, _one_law, _seed, _url, _url_of
    from sim_vehicle.hil.fc.remote_plant import SOURCES
    from sim_vehicle.physics.airframes import AIRFRAMES
    from sim_vehicle.presets import preset_arg

    p = sub.add_parser("autopilot", help="our autopilot alone: a PX4-style HIL client of a simulator (TCP 4560)",
                       description="Our autopilot (modes, missions, CSMC/TSTA/ASTRL/PID, the vehicle's MAVLink "
                       "surface) flying a simulator through PX4's simulator MAVLink API: our `sim-vehicle hil`, "
                       "jMAVSim or Gazebo. It connects to the simulator (retrying every 0.5 s), answers every "
                       "HIL_SENSOR with HIL_ACTUATOR_CONTROLS and serves ground stations like `sim-vehicle`.")
    p.add_argument("--sim", type=_url_of("tcpout", "serial"), default="tcpout://127.0.0.1:4560", metavar="URL",
                   help="simulator link: tcpout://HOST:PORT (default tcpout://127.0.0.1:4560) or "
                   "serial://DEVICE:BAUD (board-style: ground-station traffic also flows over it)")
    p.add_argument("--airframe", choices=tuple(AIRFRAMES), default="mambo",
                   help="the model the controllers fly (mass, inertia, arm, b, k, rotor limits; default mambo)")
    p.add_argument("--out", type=_url, action="append", default=None, metavar="URL",
                   help="ground-station link, repeatable; replaces udpout://127.0.0.1:14550 and "
                   "udpout://127.0.0.1:14540")
    p.add_argument("--law", type=_one_law, default="astrl", help="control law at start (default astrl)")
    p.add_argument("--preset", type=preset_arg, default="default", metavar="NAME|FILE",
                   help=f"gain set: {', '.join(PRESET_NAMES)} or a preset file (default: default)")
    p.add_argument("--seed", type=_seed, default=0,
                   help="accepted for symmetry with sim-vehicle; the autopilot draws no random numbers")
    p.add_argument("--home", type=_home, default=None, metavar="LAT,LON,ALT",
                   help="home (default 37.2939,126.9754,60; a first fix more than 1 km away becomes home)")
    p.add_argument("--state", choices=SOURCES, default="auto",
                   help="state source: auto (the simulator's HIL_STATE_QUATERNION when it sends it and the "
                   "barometer and GPS agree with it, else our estimator; default), truth, estimator")
    p.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    from sim_vehicle.signing import add_signing_args

    add_signing_args(p)
    p.add_argument("--signing-clear", action="store_true",
                   help="delete the signing state (a key set by SETUP_SIGNING; the same file as sim-vehicle's) "
                   "and exit")
    p.set_defaults(func=run)


def build(args: argparse.Namespace, *, signing: SigningSession | None = None):  # noqa: ANN201 - import-light
    """The client from parsed arguments (also used by tests and benchmarks); ``signing``: the vehicle's
    ``SigningSession`` (None: none yet)."""
    from link.frames import DEFAULT_HOME
    from link.transport import parse_url
    from sim_vehicle.hil.fc.client import HilClient
    from sim_vehicle.hil.fc.remote_plant import RemotePlant
    from sim_vehicle.physics.airframes import AIRFRAMES
    from sim_vehicle.vehicle.core import Vehicle, VehicleConfig

    home = args.home or DEFAULT_HOME
    airframe = AIRFRAMES[args.airframe]
    plant = RemotePlant(home=home, source=args.state, omega_max_rad_s=airframe.omega_max)
    vehicle = Vehicle(VehicleConfig(law=args.law, preset=args.preset, seed=args.seed, home=home), plant,
                      airframe=airframe, signing=signing)
    return HilClient(vehicle, plant, route=parse_url(args.sim).scheme == "serial")


def run(args: argparse.Namespace) -> int:
    """Build the autopilot from the parsed arguments and serve until SIGINT/SIGTERM."""
    import asyncio

    from link.errors import TransportError
    from link.profile import VEHICLE_SYSID
    from link.signing_store import SigningState, default_state_path
    from sim_vehicle.hil.fc.runner import DEFAULT_OUTPUTS, AutopilotRunner
    from sim_vehicle.signing import TrustedLinks, keeper_from_args

    if args.verbose:
        logging.getLogger().setLevel(logging.INFO)
    if args.signing_clear:
        state = SigningState(args.signing_state or default_state_path(VEHICLE_SYSID), VEHICLE_SYSID)
        print(f"removed {state.path}" if state.clear() else f"no signing state at {state.path}")
        return 0
    outputs = tuple(args.out) if args.out else DEFAULT_OUTPUTS
    trusted = TrustedLinks(args.signing_setup_link, outputs)  # the simulator link never sets the key
    keeper = keeper_from_args(args, VEHICLE_SYSID)  # the vehicle (1/1): sim-vehicle's state file
    client = build(args, signing=keeper.session)  # the law compiles in the background (AutopilotRunner.run)
    runner = AutopilotRunner(client, sim=args.sim, outputs=outputs, keeper=keeper, trusted=trusted)
    try:
        asyncio.run(runner.run())
    except TransportError as exc:
        print(f"sim-vehicle autopilot: error: {exc}", file=sys.stderr)
        return 1
    return 0
