"""The small typed error hierarchy of the application.

Every error a user or a wire can cause derives from `UamError`, so the CLI can turn it into a clear
message and an exit code instead of a traceback.
"""

from __future__ import annotations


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


class UnreachableError(ModelError):
    """An end-effector target is outside the arm's reach or its joint limits."""


class DegenerateGeometryError(ModelError):
    """Points or axes do not define a plane (coincident, collinear, parallel)."""


class LandingRefused(ModelError):
    """The landing planner refuses: `reason` is a short machine-readable code, the message says why."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class LinkError(UamError):
    """The autopilot link or the servo bus failed in a way the mission must handle."""


class FlightError(LinkError):
    """The autopilot refused or did not acknowledge a command in time."""


class ArmsError(LinkError):
    """The arms refused a command (limits, pivot rule) or a servo stopped answering."""


class JointLimitError(ArmsError):
    """A joint command is outside the joint limits or violates the pivot-separation rule."""


class MissionAborted(UamError):
    """The mission ended on purpose before landing on the roof; `reason` says why."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason
