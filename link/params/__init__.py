"""MAVLink parameter microservice: a sans-IO server (the vehicle) and client (the ground station).

Both sides are state machines: ``handle(frame, now_s)`` for each decoded frame, ``poll(now_s)`` for
timers, each returning an ``Output``. Parameter indices follow the order of the specs, 0..count−1.

Integer parameters travel **bytewise** (PX4 identity, docs/clients.md §3E): the 4 bytes of
``param_value`` are the little-endian integer, so INT32 4001 is the float 5.6e-42 on the wire.
Limitation: an integer whose bytes form a *signalling* NaN (INT32 −8388607..−4194305 and
2139095041..2143289343) cannot be carried, because CPython quiets such NaNs when a float32 becomes a
Python float; ``encode_value`` raises ``ValueError`` for them.

Server rejections (docs/architecture.md, "Bad input"): NaN, ±inf, values outside [min, max] or the type's
range, non-integers for integer types and any type other than the parameter's own get PARAM_ERROR, then
PARAM_VALUE with the unchanged value.
"""

from __future__ import annotations

from link.params.client import (
    ParamClient,
)
from link.params.server import (
    ParamServer,
)
from link.params.values import (
    ERR_DOES_NOT_EXIST,
    ERR_TYPE_MISMATCH,
    ERR_VALUE_OUT_OF_RANGE,
    INT32,
    MAX_NAME_LEN,
    REAL32,
    SUPPORTED_TYPES,
    ParamChanged,
    ParamError,
    ParamListDone,
    ParamRejected,
    ParamSetDone,
    ParamSpec,
    ParamTimeout,
    ParamValue,
    decode_value,
    encode_value,
)

__all__ = [
    "ERR_DOES_NOT_EXIST",
    "ERR_TYPE_MISMATCH",
    "ERR_VALUE_OUT_OF_RANGE",
    "INT32",
    "MAX_NAME_LEN",
    "ParamChanged",
    "ParamClient",
    "ParamError",
    "ParamListDone",
    "ParamRejected",
    "ParamServer",
    "ParamSetDone",
    "ParamSpec",
    "ParamTimeout",
    "ParamValue",
    "REAL32",
    "SUPPORTED_TYPES",
    "decode_value",
    "encode_value",
]
