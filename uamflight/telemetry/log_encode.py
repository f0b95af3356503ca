"""The flight log's raw records straight from the port samples, in the log's writer process.

The raw pipeline inputs are most of a log (about 130 000 of 177 000 records in a SITL mission: gyro, pose,
motors, arms). Building a pydantic message per sample on the control path cost more than the rest of the
logging together, so the tap queues the frozen port samples themselves and the writer encodes them here,
into the JSON their messages (uamflight.telemetry.messages GyroMsg, PoseMsg, MotorsMsg, ArmsMsg) dump.
A non-finite value falls back to the message's own encoder (it writes null, as pydantic does).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from uamflight.ports import ArmsSample, GyroSample, JointState, MotorSample, VehicleState
from uamflight.telemetry.messages import ArmsMsg, GyroMsg, MotorsMsg, PoseMsg

_dumps = json.JSONEncoder(allow_nan=False, separators=(",", ":"), check_circular=False).encode


def _joints(j: JointState) -> dict[str, Any]:
    return {
        "q_rad": j.q_rad,
        "qdot_rad_s": j.qdot_rad_s,
        "current_a": j.current_a,
        "temperature_c": j.temperature_c,
        "fault_flags": j.fault_flags,
    }


def _gyro(s: GyroSample) -> str:
    return _dumps({"t_s": s.t_s, "w_body_rad_s": (s.wx_rad_s, s.wy_rad_s, s.wz_rad_s)})


def _motors(s: MotorSample) -> str:
    return _dumps({"t_s": s.t_s, "u": s.u})


def _pose(s: VehicleState) -> str:
    return _dumps({"t_s": s.t_s, "pos_ned_m": s.pos_ned_m, "vel_ned_m_s": s.vel_ned_m_s, "q_wxyz": s.q_wxyz})


def _arms(s: ArmsSample) -> str:
    return _dumps({"t_s": s.t_s, "right": _joints(s.right), "left": _joints(s.left)})


_FAST: dict[type, Callable[[Any], str]] = {
    GyroSample: _gyro,
    MotorSample: _motors,
    VehicleState: _pose,
    ArmsSample: _arms,
}
_SLOW: dict[type, Callable[[Any], str]] = {
    GyroSample: lambda s: GyroMsg.from_sample(s).model_dump_json(),
    MotorSample: lambda s: MotorsMsg.from_sample(s).model_dump_json(),
    VehicleState: lambda s: PoseMsg.from_vehicle_state(s).model_dump_json(),
    ArmsSample: lambda s: ArmsMsg.from_sample(s).model_dump_json(),
}
#: the port sample types a raw record may be queued as
SAMPLE_TYPES = frozenset(_FAST)


def encode(obj: Any) -> str:
    """The JSON of a queued record: a port sample (see above) or a telemetry message."""
    fast = _FAST.get(type(obj))
    if fast is None:
        out: str = obj.model_dump_json()
        return out
    try:
        return fast(obj)
    except ValueError:  # NaN or infinity: JSON has neither, the message writes null
        return _SLOW[type(obj)](obj)
