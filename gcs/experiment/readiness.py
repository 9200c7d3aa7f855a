"""Before the first command of an Experiment I flight: home, the pre-arm checks, arming a vehicle that says
"not yet", and probing a ``--connect`` vehicle for what it is (``gcs.experiment.runner`` calls these).

A vehicle we did not start may be one that has just booted: PX4 sets home once its GPS has fixed and passed
its checks, answers arm with TEMPORARILY_REJECTED ("Resolve system health failures first") for a few seconds
after that, and does not report its pre-arm state in SYS_STATUS (docs/hil.md).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from typing import Any

from gcs.experiment.telemetry import FlightError

CONNECT_TIMEOUT_S = 30.0  # wall s (the vehicle process loads its compiled kernels first)
HOME_TIMEOUT_S = 30.0  # wall s for HOME_POSITION (PX4 sets home once its GPS has fixed and passed its checks)
READY_TIMEOUT_S = 60.0  # wall s for the vehicle's pre-arm checks to pass (SYS_STATUS), after home
ARM_RETRY_S = 1.0  # wall s between arm requests the vehicle refused for now (TEMPORARILY_REJECTED)
MAV_RESULT_TEMPORARILY_REJECTED = 1
_REQUEST_MESSAGE = 512
_HOME_POSITION_ID = 242


def denied_reason(v: Any, exc: Exception) -> str:
    texts = [s.text for s in v.state.statustext[-3:] if "denied" in s.text.lower()]
    return f"{exc}" + (f" ({texts[-1]})" if texts else "")


async def wait_home(v: Any) -> None:
    from gcs.client import GcsError

    if v.state.home is not None:
        return
    with contextlib.suppress(GcsError):
        await v.command(_REQUEST_MESSAGE, _HOME_POSITION_ID)
    loop = asyncio.get_running_loop()
    deadline = loop.time() + HOME_TIMEOUT_S
    while v.state.home is None:
        if loop.time() > deadline:
            raise FlightError("arm", f"no HOME_POSITION within {HOME_TIMEOUT_S:g} s")
        await asyncio.sleep(0.02)


async def wait_ready(v: Any) -> None:
    """Until the vehicle's pre-arm checks pass (SYS_STATUS's PREARM_CHECK bit, what MAVSDK's ``is_armable``
    reads; a vehicle that does not report the bit is taken as ready), bounded by READY_TIMEOUT_S. A PX4 that
    has just booted refuses to arm ("Resolve system health failures first") until its estimator is up."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + READY_TIMEOUT_S
    while v.state.prearm_ok is False:
        if loop.time() > deadline:
            texts = [t.text for t in v.state.statustext[-3:]]
            raise FlightError("arm", f"pre-arm checks still failing after {READY_TIMEOUT_S:g} s"
                              + (f" ({texts[-1]})" if texts else ""))
        await asyncio.sleep(0.05)


async def arm(v: Any, tell: Callable[[str], None]) -> None:
    """Arm; a vehicle that refuses *for now* (TEMPORARILY_REJECTED: a PX4 whose estimator is still converging
    says "Arming denied: Resolve system health failures first", and does not report its pre-arm state in
    SYS_STATUS) is asked again every ``ARM_RETRY_S`` until READY_TIMEOUT_S, as a pilot presses arm again;
    DENIED and every other refusal fail at once."""
    from gcs.client import CommandError

    loop = asyncio.get_running_loop()
    deadline = loop.time() + READY_TIMEOUT_S
    told = False
    while True:
        try:
            await v.arm()
            return
        except CommandError as exc:
            await asyncio.sleep(0.05)  # the STATUSTEXT saying why follows the ACK
            if exc.result != MAV_RESULT_TEMPORARILY_REJECTED or loop.time() + ARM_RETRY_S > deadline:
                raise FlightError("arm", denied_reason(v, exc)) from None
            if not told:
                told = True
                tell(f"not ready yet ({denied_reason(v, exc)}): asking again every "
                               f"{ARM_RETRY_S:g} s for up to {READY_TIMEOUT_S:g} s")
            await asyncio.sleep(ARM_RETRY_S)


#: label of a vehicle that runs none of our laws (no CTL_LAW parameter), by its HEARTBEAT's MAV_AUTOPILOT
AUTOPILOT_LABELS = {12: "px4", 3: "ardupilot"}


def vehicle_label(autopilot: int | None) -> str:
    """What ``gcs experiment --connect`` calls a vehicle without ``CTL_LAW``: ``px4``, ``ardupilot`` or
    ``vehicle``."""
    return AUTOPILOT_LABELS.get(autopilot if autopilot is not None else -1, "vehicle")


async def probe(url: str, signing_key: bytes | None = None) -> str | None:
    """Connect to ``url`` once (no recording; signing with ``signing_key`` when given): None when the vehicle has
    ``CTL_LAW`` (it runs our laws), else its label (:func:`vehicle_label`). Raises FlightError("connect", ...)
    when nothing answers."""
    from gcs.client import GcsError, ParamError, Vehicle

    try:
        v = await Vehicle.connect(url, timeout_s=CONNECT_TIMEOUT_S, signing_key=signing_key)
    except GcsError as exc:
        raise FlightError("connect", str(exc)) from None
    try:
        try:
            await v.get_param("CTL_LAW")
        except ParamError:
            return vehicle_label(v.autopilot)
        return None
    finally:
        await v.close()
