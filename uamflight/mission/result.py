"""What a mission reports: phases with their times, contacts, the plane, the plan, the outcome."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from uamflight.model.landing import LandingPlan
from uamflight.model.surface import Plane
from uamflight.ports import ArmSide

Outcome = Literal["landed", "aborted", "failed"]


@dataclass
class PhaseRecord:
    name: str
    start_s: float
    end_s: float | None = None
    note: str = ""


@dataclass
class ContactRecord:
    arm: ArmSide
    t_s: float
    onset_t_s: float
    point_world_m: tuple[float, float, float]
    p_e_body_m: tuple[float, float, float]
    tau_nm: tuple[float, float, float]
    angle_deg: float
    method: str = "torque"  # "torque" (observer) or "blocked" (servo lag behind the stroke target)
    # When the pressing arm confirmed a torque contact, and how: "residual" (it stayed for probing.confirm_s)
    # or "blocked" (the end-effector stopped meanwhile); None / "" when not confirmed (off, blocked contacts).
    confirmed_t_s: float | None = None
    confirmed_by: str = ""


@dataclass
class RejectedContact:
    t_s: float
    why: str
    tau_nm: tuple[float, float, float]


@dataclass
class MissionResult:
    outcome: Outcome = "failed"
    reason: str = ""
    message: str = ""
    phases: list[PhaseRecord] = field(default_factory=list)
    contacts: list[ContactRecord] = field(default_factory=list)
    rejected: list[RejectedContact] = field(default_factory=list)
    plane: Plane | None = None
    plan: LandingPlan | None = None
    mode_3d: bool = False
    bias_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pipeline: dict[str, int] = field(default_factory=dict)  # the pipeline's counters at the end of the run
    landed: bool = False
    disarmed: bool = False

    def begin(self, name: str, t_s: float) -> PhaseRecord:
        if self.phases and self.phases[-1].end_s is None:
            self.phases[-1].end_s = t_s
        rec = PhaseRecord(name, t_s)
        self.phases.append(rec)
        return rec

    def end_open_phase(self, t_s: float) -> None:
        if self.phases and self.phases[-1].end_s is None:
            self.phases[-1].end_s = t_s
