"""What a mission reports: phases with their times, contacts, the plane, the plan, the outcome."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from uamflight.model.landing import LandingPlan
from uamflight.model.surface import Plane
from uamflight.ports import ArmSide
from uamflight.reasons import Reason

# "landed" is on the roof (a flight home that touched down there is "aborted", with `touched_down`).
Outcome = Literal["landed", "aborted", "failed"]
PhaseName = Literal[
    "preflight", "takeoff", "approach", "probe", "plan", "confirm", "align", "set_arms", "land",
    "failsafe", "done",
]  # fmt: skip
# How a contact was detected: "torque" (the observer's residual), "blocked" (the end-effector stood
# still in the world while its stroke target went on) or "load" (the probing arm's servo currents).
ContactMethod = Literal["torque", "blocked", "load"]
# How the pressing arm confirmed a contact: "residual" (the torque stayed for probing.confirm_s),
# "blocked" (the end-effector stopped meanwhile) or "load" (the load stayed for load_detector.confirm_s and
# the body torque agreed).
ConfirmedBy = Literal["residual", "blocked", "load"]


@dataclass
class PhaseRecord:
    name: PhaseName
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
    method: ContactMethod = "torque"
    # When and how the pressing arm confirmed a torque contact; None / "" when not confirmed (confirmation
    # off, blocked contacts).
    confirmed_t_s: float | None = None
    confirmed_by: ConfirmedBy | Literal[""] = ""
    # The contacting arm's joint angles and the attitude the point was placed with, for the plane's
    # interval; None where unknown (the interval is then not computed).
    q_rad: tuple[float, float, float] | None = None
    q_wxyz: tuple[float, float, float, float] | None = None
    # Left out of the plane as an outlier (model.robust_plane): its distance to the others' plane [m].
    outlier_distance_m: float | None = None
    # The load channel's push-back force when the contact was detected [N]; None when it was not listening.
    force_n: float | None = None


@dataclass
class RejectedContact:
    t_s: float
    why: str
    tau_nm: tuple[float, float, float]


@dataclass
class MissionResult:
    outcome: Outcome = "failed"
    # A Reason; a plain str only where wirerun reports the class name of an exception that escaped the run
    # (kept as it is: the --json reason is an interface).
    reason: Reason | str = Reason.NONE
    message: str = ""
    phases: list[PhaseRecord] = field(default_factory=list)
    contacts: list[ContactRecord] = field(default_factory=list)
    rejected: list[RejectedContact] = field(default_factory=list)
    plane: Plane | None = None
    plan: LandingPlan | None = None
    mode_3d: bool = False
    bias_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pipeline: dict[str, int] = field(default_factory=dict)  # the pipeline's counters at the end of the run
    touched_down: bool = (
        False  # the mission's touchdown rule held: on the roof, or at home after a flight back
    )
    disarmed: bool = False

    def begin(self, name: PhaseName, t_s: float) -> PhaseRecord:
        if self.phases and self.phases[-1].end_s is None:
            self.phases[-1].end_s = t_s
        rec = PhaseRecord(name, t_s)
        self.phases.append(rec)
        return rec

    def end_open_phase(self, t_s: float) -> None:
        if self.phases and self.phases[-1].end_s is None:
            self.phases[-1].end_s = t_s
