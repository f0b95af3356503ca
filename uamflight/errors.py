"""The small typed error hierarchy of the application.

Every error a user or a wire can cause derives from `UamError`, so the CLI can turn it into a clear
message and an exit code instead of a traceback. An error the mission ends on carries its `reason`
(`uamflight.reasons.Reason`): a class attribute for the link and model errors, per instance for
`LandingRefused` and `MissionAborted`. A class's reason is part of the `--json` interface: a subclass
names its own, so renaming a class changes no reason.
"""

from __future__ import annotations

from uamflight.reasons import Reason


class UamError(Exception):
    """Root of every error uamflight raises on purpose."""


class ConfigError(UamError):
    """A configuration file is missing, unreadable or invalid.

    `problems` holds one line per problem, formatted `FILE: path.to.field: message`.
    """

    def __init__(self, problems: list[str]) -> None:
        super().__init__("\n".join(problems))
        self.problems = problems


class ModelError(UamError):
    """Root of the pure-math errors (kinematics, surface fit, landing plan)."""

    reason: Reason = Reason.MODEL_ERROR


class UnreachableError(ModelError):
    """An end-effector target is outside the arm's reach or its joint limits."""

    reason: Reason = Reason.UNREACHABLE_ERROR


class DegenerateGeometryError(ModelError):
    """Points or axes do not define a plane (coincident, collinear, parallel)."""

    reason: Reason = Reason.DEGENERATE_GEOMETRY_ERROR


class LandingRefused(ModelError):
    """The landing planner refuses: `reason` is a short machine-readable code, the message says why."""

    reason: Reason = Reason.LANDING_REFUSED

    def __init__(self, reason: Reason, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class LinkError(UamError):
    """The autopilot link or the servo bus failed in a way the mission must handle."""

    reason: Reason = Reason.LINK_ERROR


class FlightError(LinkError):
    """The autopilot refused or did not acknowledge a command in time."""

    reason: Reason = Reason.FLIGHT_ERROR


class ArmsError(LinkError):
    """The arms refused a command (limits, pivot rule) or a servo stopped answering."""

    reason: Reason = Reason.ARMS_ERROR


class JointLimitError(ArmsError):
    """A joint command is outside the joint limits or violates the pivot-separation rule."""

    reason: Reason = Reason.JOINT_LIMIT_ERROR


class MissionAborted(UamError):
    """The mission ended on purpose before landing on the roof; `reason` says why."""

    def __init__(self, reason: Reason, message: str) -> None:
        super().__init__(message)
        self.reason = reason


# --- Feetech servo bus (uamflight.backends.feetech) -------------------------------------------------------


class ServoError(ArmsError):
    """Root of the servo-bus errors: the wire, a servo's reply, or the port itself."""

    reason: Reason = Reason.SERVO_ERROR


class ServoBusError(ServoError):
    """The serial port cannot be opened or failed while in use (unplugged adapter, bad path)."""

    reason: Reason = Reason.SERVO_BUS_ERROR


class ServoTimeout(ServoError):
    """Servo(s) did not reply within the transaction deadline.

    `servo_id` is the first silent servo, `servo_ids` all of them; `received` holds the replies that did
    arrive in a group read (id -> (error byte, data)), so a caller can keep the servos that answered.
    """

    reason: Reason = Reason.SERVO_TIMEOUT

    def __init__(
        self,
        servo_ids: tuple[int, ...],
        deadline_s: float,
        received: dict[int, tuple[int, bytes]] | None = None,
    ) -> None:
        ids = ", ".join(str(i) for i in servo_ids)
        super().__init__(f"servo {ids}: no reply within {deadline_s * 1e3:.2f} ms")
        self.servo_id = servo_ids[0]
        self.servo_ids = servo_ids
        self.deadline_s = deadline_s
        self.received = dict(received or {})


class ServoChecksumError(ServoError):
    """A frame on the bus had a bad checksum. `servo_id` is the ID byte of that frame (may be corrupt too)."""

    reason: Reason = Reason.SERVO_CHECKSUM_ERROR

    def __init__(self, servo_id: int | None, message: str = "") -> None:
        super().__init__(message or f"servo {servo_id}: corrupted reply (bad checksum)")
        self.servo_id = servo_id


class ServoProtocolError(ServoError):
    """A well-formed frame that is not the reply we asked for (wrong ID, wrong length)."""

    reason: Reason = Reason.SERVO_PROTOCOL_ERROR

    def __init__(self, servo_id: int | None, message: str) -> None:
        super().__init__(message)
        self.servo_id = servo_id


class ServoFault(ServoError):
    """A servo replied with error bits set (voltage, angle, overheat, overcurrent, overload)."""

    reason: Reason = Reason.SERVO_FAULT

    def __init__(self, servo_id: int, flags: int, names: tuple[str, ...] = ()) -> None:
        what = ", ".join(names) if names else f"0x{flags:02x}"
        super().__init__(f"servo {servo_id}: fault {what}")
        self.servo_id = servo_id
        self.flags = flags
        self.names = names


class ServoLost(ServoError):
    """Servo(s) stopped answering during flight; the arms went to their configured safe state."""

    reason: Reason = Reason.SERVO_LOST

    def __init__(self, servo_ids: tuple[int, ...], action: str) -> None:
        ids = ", ".join(str(i) for i in servo_ids)
        super().__init__(f"servo {ids} lost; arms in safe state '{action}'")
        self.servo_ids = servo_ids
        self.action = action
