"""Pydantic models of every telemetry topic and of the command queryable (DESIGN.md section 6).

Payloads are the JSON of these models; `uamflight telemetry schema` prints their JSON schemas. Frames and
units are in the field names: world NED, body FRD, SI units. Every message carries `t_s`, the time on the
vehicle's Clock (sim time in SITL), which is also what the publisher rate-limits on.

Building a model validates it (a few microseconds); the control path may use `Model.model_construct(...)`
for the high-rate streams where the values come from typed code, and the `from_*` helpers below do so.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from pydantic import BaseModel, ConfigDict, Field

if TYPE_CHECKING:
    from uamflight.ports import ArmsSample, GyroSample, JointState, MotorSample, VehicleState

Vec3 = tuple[float, float, float]
Side = Literal["right", "left"]


class Msg(BaseModel):
    """Base of every message: unknown keys are errors (a renamed field must not pass silently)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    t_s: float = Field(description="vehicle Clock time [s]")


class StateMsg(Msg):
    phase: str = Field(default="unknown", max_length=64, description="mission phase name")
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    q_wxyz: tuple[float, float, float, float] = Field(description="attitude, body to world, unit quaternion")
    armed: bool
    landed: bool
    mode: str = Field(max_length=32, description="autopilot flight mode")
    battery_v: float
    battery_remaining: float = Field(description="0..1")

    @classmethod
    def from_vehicle_state(cls, s: VehicleState, phase: str) -> StateMsg:
        return cls.model_construct(
            t_s=s.t_s,
            phase=phase,
            pos_ned_m=s.pos_ned_m,
            vel_ned_m_s=s.vel_ned_m_s,
            q_wxyz=s.q_wxyz,
            armed=s.armed,
            landed=s.landed,
            mode=s.mode,
            battery_v=s.battery_v,
            battery_remaining=s.battery_remaining,
        )


class ObserverMsg(Msg):
    tau_body_nm: Vec3 = Field(description="tau_hat, external torque estimate, body FRD [N m]")
    threshold_nm: float = Field(description="detector threshold [N m]")
    armed: bool = Field(description="detector listening (probing)")


class JointsMsg(BaseModel):
    """One arm's joints (q1 pivot, q2 out of plane, q3 elbow)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    q_rad: Vec3
    qdot_rad_s: Vec3
    current_a: Vec3
    temperature_c: Vec3
    fault_flags: tuple[int, int, int]

    @classmethod
    def from_joint_state(cls, j: JointState) -> JointsMsg:
        return cls.model_construct(
            q_rad=j.q_rad,
            qdot_rad_s=j.qdot_rad_s,
            current_a=j.current_a,
            temperature_c=j.temperature_c,
            fault_flags=j.fault_flags,
        )


class ArmsMsg(Msg):
    right: JointsMsg
    left: JointsMsg

    @classmethod
    def from_sample(cls, s: ArmsSample) -> ArmsMsg:
        return cls.model_construct(
            t_s=s.t_s, right=JointsMsg.from_joint_state(s.right), left=JointsMsg.from_joint_state(s.left)
        )


class ContactMsg(Msg):
    arm: Side | None = Field(description="which arm touched; None: no arm's moment within the angle gate")
    point_world_m: Vec3 | None = Field(description="contact point, world NED [m]")
    tau_body_nm: Vec3
    angle_deg: float | None = Field(description="angle between tau_hat and the winning arm's moment")
    onset_t_s: float | None = None


class SurfaceMsg(Msg):
    normal_ned: Vec3 = Field(description="unit normal pointing up (n_z < 0)")
    centroid_ned_m: Vec3
    incline_deg: float
    heading_deg: float = Field(description="downhill heading from north [deg]")
    residual_m: float = Field(description="RMS fit residual [m]")
    n_points: int
    incline_ci95_deg: float | None = Field(
        default=None, description="95 % half-width of the incline [deg] (None: not known)"
    )
    heading_ci95_deg: float | None = Field(
        default=None, description="95 % half-width of the heading [deg] (None: assumed, 2-point plane)"
    )


class LandingMsg(Msg):
    approach_ned_m: Vec3
    touchdown_ned_m: Vec3
    yaw_deg: float
    incline_deg: float
    ee_right_body_m: Vec3 = Field(description="right end-effector setpoint, body FRD [m]")
    ee_left_body_m: Vec3


class HealthMsg(Msg):
    links_ok: dict[str, bool] = Field(default_factory=dict, description="flight, arms, ... link status")
    gyro_rate_hz: float | None = None
    drops: dict[str, int] = Field(default_factory=dict, description="telemetry hand-off drops per topic")
    commands_refused: int = 0
    log_drops: int = 0
    gyro_dropped: int = Field(default=0, description="gyro samples the rate-step filter withheld (spikes)")


LogLevel = Literal["debug", "info", "warning", "error"]


class LogMsg(Msg):
    level: LogLevel
    text: str = Field(max_length=2000)


# --- raw pipeline inputs (flight log only; replay reads them back) ---------------------------------------


class GyroMsg(Msg):
    w_body_rad_s: Vec3

    @classmethod
    def from_sample(cls, s: GyroSample) -> GyroMsg:
        return cls.model_construct(t_s=s.t_s, w_body_rad_s=(s.wx_rad_s, s.wy_rad_s, s.wz_rad_s))


class MotorsMsg(Msg):
    u: tuple[float, ...] = Field(description="normalized motor commands 0..1, vehicle rotor order")

    @classmethod
    def from_sample(cls, s: MotorSample) -> MotorsMsg:
        return cls.model_construct(t_s=s.t_s, u=s.u)


class PoseMsg(Msg):
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    q_wxyz: tuple[float, float, float, float]

    @classmethod
    def from_vehicle_state(cls, s: VehicleState) -> PoseMsg:
        return cls.model_construct(
            t_s=s.t_s, pos_ned_m=s.pos_ned_m, vel_ned_m_s=s.vel_ned_m_s, q_wxyz=s.q_wxyz
        )


class DetectorMsg(Msg):
    """Detector armed/disarmed and bias calibration begin/end, as the flight did them (for replay)."""

    event: Literal["arm", "disarm", "bias_begin", "bias_end", "level"]
    bias_nm: Vec3 = Field(default=(0.0, 0.0, 0.0), description="calibrated bias (bias_end) [N m]")
    level_q_wxyz: tuple[float, float, float, float] = Field(
        default=(1.0, 0.0, 0.0, 0.0), description="level bias measured on the pad (level), w x y z"
    )


class StrokeMsg(Msg):
    """What the blocked and load channels saw of one arm's stroke: its start, each tick's check, and where
    the arm stopped advancing ("end": its load channel stops listening)."""

    event: Literal["begin", "check", "end"]
    side: Side
    p_ee_world_m: Vec3 = Field(default=(0.0, 0.0, 0.0), description="end-effector, world NED (check) [m]")
    p_ee_body_m: Vec3 = Field(description="end-effector from the measured joints, body FRD [m]")
    dir_body: Vec3 = Field(default=(0.0, 0.0, 0.0), description="unit stroke direction, body FRD (begin)")
    q_rad: Vec3 | None = Field(default=None, description="the arm's measured joints (check) [rad]")
    q_wxyz: tuple[float, float, float, float] | None = Field(
        default=None, description="the attitude the end-effector was placed with (check), w x y z"
    )


# --- commands --------------------------------------------------------------------------------------------

COMMANDS = ("abort", "status", "confirm")


class CommandRequest(BaseModel):
    """Payload of a `uam/<id>/cmd/<name>` query. The ground-station id and signature travel in the
    query attachment (see `uamflight.telemetry.auth`), so the payload itself holds no secret."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)  # args: no 1e999 -> inf

    reason: str = Field(default="", max_length=200, description="operator's note, logged")
    args: dict[str, str | float | int | bool] = Field(default_factory=dict)


class CommandReply(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    ok: bool
    command: str
    refused: bool = Field(default=False, description="the caller is not an authorized ground station")
    message: str = ""
    data: dict[str, object] = Field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class StreamsSample:
    """One sample of the mission's streams as the telemetry tap reads it (100 Hz): the flight log queues
    this and its writer process makes the messages (`stream_messages`), so the control loop does not."""

    t_s: float
    phase: str
    vehicle: VehicleState
    tau_body_nm: Vec3
    threshold_nm: float
    detector_armed: bool
    arms: ArmsSample | None


def stream_messages(s: StreamsSample) -> list[tuple[str, Msg]]:
    """The state, observer and (with a joint sample) arms messages of one sample, in that order."""
    # Stamped with the sampling time (the estimate itself updates at the autopilot's 50 Hz), so the
    # publisher's rate limit sees an even stream.
    state = StateMsg.from_vehicle_state(s.vehicle, s.phase).model_copy(update={"t_s": s.t_s})
    observer = ObserverMsg.model_construct(
        t_s=s.t_s, tau_body_nm=s.tau_body_nm, threshold_nm=s.threshold_nm, armed=s.detector_armed
    )
    out: list[tuple[str, Msg]] = [("state", state), ("observer", observer)]
    if s.arms is not None:
        out.append(("arms", ArmsMsg.from_sample(s.arms)))
    return out


#: Topic name (the key chunk after `uam/<vehicle_id>/`) -> model. `raw/*` are logged, not published.
TOPICS: dict[str, type[Msg]] = {
    "state": StateMsg,
    "observer": ObserverMsg,
    "arms": ArmsMsg,
    "contact": ContactMsg,
    "surface": SurfaceMsg,
    "landing": LandingMsg,
    "health": HealthMsg,
    "log": LogMsg,
}
RAW_TOPICS: dict[str, type[Msg]] = {
    "raw/gyro": GyroMsg,
    "raw/motors": MotorsMsg,
    "raw/arms": ArmsMsg,
    "raw/pose": PoseMsg,
    "raw/detector": DetectorMsg,
    "raw/stroke": StrokeMsg,
}
#: Events: never rate-limited, published reliably (BLOCK + INTERACTIVE_HIGH).
EVENT_TOPICS = frozenset({"contact", "surface", "landing", "log"})


def schemas() -> dict[str, dict[str, object]]:
    """JSON schema of every topic's and command's model, by topic name."""
    out: dict[str, dict[str, object]] = {
        name: m.model_json_schema() for name, m in {**TOPICS, **RAW_TOPICS}.items()
    }
    out["cmd/request"] = CommandRequest.model_json_schema()
    out["cmd/reply"] = CommandReply.model_json_schema()
    return out
