"""``sim-vehicle hil``: the HIL bridge's command line (argv is parsed by ``sim_vehicle.cli``)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path


def default_state_path() -> Path:
    """The bridge's own signing state file: ``$XDG_STATE_HOME/astrl-flight/signing-sysid1-compid25.json``.

    Not the vehicle's (``signing-sysid1.json``): the bridge is another component (25) of the system, and a bridge
    and ``sim-vehicle`` or ``sim-vehicle autopilot`` (compid 1) on one machine each keep their own key and
    timestamps. Named after the identity the bridge starts with; it keeps the same file when it follows a
    controller of another sysid."""
    from link.profile import BRIDGE_COMPID, VEHICLE_SYSID
    from link.signing_store import default_state_path as vehicle_path

    return vehicle_path(VEHICLE_SYSID).with_name(f"signing-sysid{VEHICLE_SYSID}-compid{BRIDGE_COMPID}.json")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``hil`` subcommand to the subparsers ``sub``; it runs :func:`run`."""
    from sim_vehicle.cli import _home, _seed, _speed, _url, _url_of
    from sim_vehicle.physics.airframes import AIRFRAMES

    p = sub.add_parser("hil", help="HIL bridge: our plant as the simulator of PX4's simulator API (TCP 4560)",
                       description="Our quadrotor plant and sensor models on PX4's simulator MAVLink API: a flight "
                       "controller (PX4 SITL, a board in HITL, our autopilot) connects and flies it in lockstep.")
    p.add_argument("--autopilot", type=_url_of("tcpin", "serial"), default="tcpin://127.0.0.1:4560", metavar="URL",
                   help="flight-controller link: tcpin://HOST:PORT (default tcpin://127.0.0.1:4560, PX4 SITL connects; "
                   "the link is unsigned: give 0.0.0.0 only on a network you trust) "
                   "or serial://DEVICE:BAUD (a board in HITL; then non-HIL traffic is routed to the --out links)")
    p.add_argument("--airframe", choices=tuple(AIRFRAMES), default="mambo",
                   help="plant parameters: mambo (Table 1, default) or iris (PX4's airframe 10016 flies it)")
    p.add_argument("--out", type=_url, action="append", default=None, metavar="URL",
                   help="ground-station link, repeatable (default udpout://127.0.0.1:14550)")
    p.add_argument("--speed", type=_speed, default=1.0,
                   help="cap on simulation speed, x real time (0 = as fast as the controller answers)")
    p.add_argument("--seed", type=_seed, default=0, help="random seed for sensor noise and wind (default 0)")
    p.add_argument("--home", type=_home, default=None, metavar="LAT,LON,ALT",
                   help="home position (default 37.2939,126.9754,60)")
    p.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    from sim_vehicle.signing import add_signing_args

    add_signing_args(p)
    p.add_argument("--signing-clear", action="store_true",
                   help="delete the bridge's signing state (a key set by SETUP_SIGNING) and exit")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Build the bridge from the parsed arguments and serve until SIGINT/SIGTERM."""
    import asyncio
    import time

    from link.errors import TransportError
    from link.frames import DEFAULT_HOME
    from link.profile import VEHICLE_SYSID
    from link.signing_store import SigningState
    from link.transport import parse_url
    from sim_vehicle.hil.simulator.bridge import Bridge, BridgeConfig
    from sim_vehicle.hil.simulator.runner import DEFAULT_OUTPUTS, BridgeRunner
    from sim_vehicle.signing import TrustedLinks, keeper_from_args

    if args.verbose:
        logging.getLogger().setLevel(logging.INFO)
    if args.signing_clear:
        state = SigningState(args.signing_state or default_state_path(), VEHICLE_SYSID)
        print(f"removed {state.path}" if state.clear() else f"no signing state at {state.path}")
        return 0
    outputs = tuple(args.out) if args.out else DEFAULT_OUTPUTS
    trusted = TrustedLinks(args.signing_setup_link, outputs)  # SETUP_SIGNING from ground stations only
    keeper = keeper_from_args(args, VEHICLE_SYSID, state_path=default_state_path())
    serial = parse_url(args.autopilot).scheme == "serial"
    bridge = Bridge(BridgeConfig(airframe=args.airframe, seed=args.seed, home=args.home or DEFAULT_HOME,
                                 utc_start_usec=time.time_ns() // 1000, route=serial), signing=keeper.session)
    runner = BridgeRunner(bridge, autopilot=args.autopilot, outputs=outputs, speed=args.speed, keeper=keeper,
                          trusted=trusted)
    try:
        asyncio.run(runner.run())
    except TransportError as exc:
        print(f"sim-vehicle hil: error: {exc}", file=sys.stderr)
        return 1
    return 0
