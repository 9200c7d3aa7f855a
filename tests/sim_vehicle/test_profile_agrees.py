"""The kernel's law index (``controllers.params``) and our MAVLink profile's law codes (``link.profile``) agree,
and the CTL array the vehicle emits has the profile's layout: ``Ctl.SIZE`` values, the law's code at ``Ctl.LAW``.

``controllers`` imports no ``link``; ``sim_vehicle`` maps between the two, so this is the test that they agree.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers import params as kernel
from controllers.presets import preset
from link import profile
from link.codec import Codec
from link.dialect import mav
from link.params.values import encode_value
from sim_vehicle.vehicle.core import Vehicle, VehicleConfig

GCS = Codec(sysid=255, compid=190)


def test_kernel_law_index_agrees_with_profile_codes() -> None:
    assert kernel.LAW_NAMES == profile.LAW_NAMES
    by_kernel = {"csmc": kernel.LAW_CSMC, "tsta": kernel.LAW_TSTA, "astrl": kernel.LAW_ASTRL, "pid": kernel.LAW_PID}
    assert by_kernel == profile.LAW_CODES
    for name, code in profile.LAW_CODES.items():
        assert preset("default", name).law_id == code == profile.law_code(name)
        assert profile.law_name(float(code)) == name


def _ctl_arrays(frames: list[bytes]) -> list[list[float]]:
    out = []
    for data in frames:
        for frame in GCS.decode_datagram(data):
            if frame.name == "DEBUG_FLOAT_ARRAY" and frame.msg.array_id == profile.CTL_ARRAY_ID:
                assert frame.msg.name == profile.CTL_ARRAY_NAME
                out.append(list(frame.msg.data))
    return out


def _tick(v: Vehicle, n: int, t0_s: float) -> list[bytes]:
    frames: list[bytes] = []
    for i in range(n):
        frames.extend(v.tick(t0_s + 0.01 * i))
    return frames


@pytest.mark.parametrize("law", profile.LAW_NAMES)
def test_ctl_array_has_the_profile_layout(law: str) -> None:
    v = Vehicle(VehicleConfig(law=law))
    arrays = _ctl_arrays(_tick(v, 5, 0.0))
    assert arrays, "no CTL array in 5 control periods (50 Hz stream)"
    data = arrays[-1]
    assert len(profile.CTL_LAYOUT) == profile.Ctl.SIZE
    assert data[profile.Ctl.LAW] == profile.LAW_CODES[law]
    assert profile.ctl_law(data) == law
    assert all(x == 0.0 for x in data[profile.Ctl.SIZE:])  # the rest of DEBUG_FLOAT_ARRAY's 58 floats
    values = v.telemetry.ctl_values()
    assert len(values) == profile.Ctl.SIZE
    np.testing.assert_array_equal(np.float32(values[profile.Ctl.U]), np.float32(v.autopilot.u))


def test_ctl_law_follows_a_ctl_law_param_set() -> None:
    """A ground station's PARAM_SET CTL_LAW (the profile's code) switches the law the CTL array names."""
    v = Vehicle(VehicleConfig(law="astrl"))
    _tick(v, 3, 0.0)
    code = profile.law_code("PID")
    wire = encode_value(float(code), mav.MAV_PARAM_TYPE_INT32)  # integers travel bytewise
    msg = mav.MAVLink_param_set_message(1, 1, b"CTL_LAW", wire, mav.MAV_PARAM_TYPE_INT32)
    v.receive(GCS.encode(msg), 0.05)
    assert v.autopilot.law == "pid"
    data = _ctl_arrays(_tick(v, 5, 0.1))[-1]
    assert data[profile.Ctl.LAW] == code and profile.ctl_law(data) == "pid"
