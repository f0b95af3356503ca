"""The probing, search and after-contact sections of the mission config (config/mission.yaml):
how the arms stroke for the roof, how the search goes lower, and how a touched arm gets out of the way."""

from __future__ import annotations

import math
from typing import Annotated, Literal, Self

from pydantic import Field, model_validator

from uamflight.config.base import Dir3, Strict, Vec3

# A joint angle [rad]: the vehicle config has the real limits, this only refuses what is no angle at all.
JointRad = Annotated[float, Field(ge=-2 * math.pi, le=2 * math.pi, allow_inf_nan=False)]
Joints3 = tuple[JointRad, JointRad, JointRad]


class ProbingConfig(Strict):
    """Probing: arms to the probing pose, end-effectors advance along a body direction."""

    direction_body: Dir3 = Field(default=(0.0, -0.2, 1.0), description="advance direction, body FRD [-]")
    mirror_left: bool = Field(
        default=True,
        description="the left arm advances along direction_body mirrored in y (the seed drove both arms "
        "along the same body direction)",
    )
    speed_m_s: float = Field(default=0.15, gt=0.0, le=1.0, description="end-effector speed [m/s]")
    # The joint speed every arm move is commanded at (to the probing pose, back along a stroke, raised,
    # to the landing pose; a stroke's goal advances at speed_m_s and the servos follow it at up to
    # this), capped by the vehicle's max_joint_speed_rad_s.
    arm_move_speed_rad_s: float = Field(
        default=0.8, gt=0.0, le=2.0, description="joint speed of the arms' moves [rad/s]"
    )
    start_body_m: dict[Literal["right", "left"], Vec3] = Field(
        # The seed's (0, +-0.35, 0.1) lies inside the workspace's inner hole (0.455 m from the pivot).
        default={"right": (0.0, 0.40, 0.25), "left": (0.0, -0.40, 0.25)},
        description="end-effector stroke start points, body FRD [m]",
    )
    pose_q_rad: dict[Literal["right", "left"], Joints3] = Field(
        default={"right": (math.pi / 3, 0.0, 1.6), "left": (-math.pi / 3, 0.0, -1.6)},
        description="arm pose before probing [rad]",
    )
    workspace_margin_m: float = Field(
        default=0.02, ge=0.0, le=0.5, description="stop this short of reach [m]"
    )
    first_arm: Literal["right", "left", "auto"] = Field(default="auto", description="which arm probes first")
    # Refining (landing.max_incline_ci95_deg): once a plane is known, each further contact is taken at a
    # spot along the body x axis (0, +-mode_3d.shift_m, +-2 shift_m, each arm), the vehicle placed so
    # that the stroke starts refine_margin_m before the predicted touch (wider where the plane is less
    # sure), instead of searching down from above. refine_spots "designed": the spot whose contact would
    # narrow the incline most (model.spot_design); "ordered": steps 0, +1, -1, +2, -2 in turn.
    max_contacts: int = Field(default=7, ge=2, le=10, description="probing budget: contacts at most")
    refine_spots: Literal["designed", "ordered"] = Field(
        default="designed", description="how the next refining spot is chosen"
    )
    refine_to_ci95_deg: float | None = Field(
        default=None,
        gt=0.0,
        le=30.0,
        description="probe more while the incline's 95 % half-width is wider [deg]; None: the landing's",
    )
    refine_margin_m: float = Field(
        default=0.06, gt=0.0, le=0.3, description="a refining stroke starts this far before the touch [m]"
    )
    # Second contact channel: the end-effector (FK of the measured joints, placed with the pose) stops
    # advancing in the world while the stroke goes on, because the roof holds it and the arm pushes
    # the vehicle away. It catches touches whose force line passes near the CoM (the uphill arm on a
    # steep roof gives almost no roll torque). Above hover position noise (~1 cm). 0 switches it off.
    blocked_lag_m: float = Field(
        default=0.04, ge=0.0, le=0.5, description="arm extension while the end-effector stands still [m]"
    )
    blocked_hold_s: float = Field(
        default=0.3, ge=0.0, le=5.0, description="end-effector still at least this long [s]"
    )
    max_press_torque_nm: float = Field(
        default=2.0,
        ge=0.0,
        le=20.0,
        description="a stroke whose torque residual exceeds this is pressing: it stops there [N m]; 0 = off",
    )
    blocked_still_m: float = Field(
        default=0.015,
        gt=0.0,
        le=0.2,
        description="end-effector world motion that still counts as standing [m]",
    )
    # Confirmation of a torque contact: the stroke goes on (the arm keeps pressing) for confirm_s; the
    # residual about the detection axis, with its sign, averaged over the window's last quarter, must be
    # at least confirm_fraction x the threshold and confirm_peak_ratio x its peak since the detection.
    # The roof keeps pushing back on a pressing arm; an impulse in free air decays with the observer's 1/K.
    confirm_s: float = Field(
        default=0.4, ge=0.0, le=2.0, description="press and watch the residual this long [s]; 0 = off"
    )
    confirm_fraction: float = Field(
        default=0.4, gt=0.0, le=1.0, description="residual kept at the end, of detector.threshold_nm [-]"
    )
    confirm_peak_ratio: float = Field(
        default=0.3, ge=0.0, le=1.0, description="residual kept at the end, of its peak in the window [-]"
    )

    @model_validator(mode="after")
    def _dir(self) -> Self:
        if math.hypot(*self.direction_body) < 1e-6:
            raise ValueError("direction_body must not be zero")
        return self


class SearchConfig(Strict):
    step_down_m: float = Field(default=0.1, gt=0.0, le=1.0, description="descend after an empty probe [m]")
    max_depth_m: float = Field(default=0.6, ge=0.0, le=10.0, description="give up below start - this [m]")
    # An arm that stroked to its workspace end without a touch found free air all along it; one search
    # step lower, all but the step's last part of the same stroke is free air too (a plane roof). The arm
    # moves there at servo speed and strokes slowly only from there (the seed strokes the whole way).
    skip_free_air: bool = Field(default=True, description="move fast through the stroke's known free air")
    free_air_margin_m: float = Field(
        default=0.06,
        ge=0.0,
        le=0.5,
        description="slow stroke this much earlier than the free air ends [m]: the stroke's sideways "
        "shift (0.02 m per 0.1 m step), the hover's position error, the end-effector's size",
    )


class AfterContactConfig(Strict):
    climb_m: float = Field(default=0.4, ge=0.0, le=2.0, description="climb after a contact [m]")
    raise_arm_m: float = Field(default=0.2, ge=0.0, le=1.0, description="lift the contacted arm at least [m]")
    # Arm up and to its side (end-effector ~0.6 m above the body at |y| 0.36 m): clear of a 45 deg roof
    # on the uphill side, where the probing pose still touches it.
    raised_q_rad: dict[Literal["right", "left"], Joints3] = Field(
        default={"right": (0.35, 0.0, 0.5), "left": (-0.35, 0.0, -0.5)},
        description="pose of a contacted arm while the other probes [rad]",
    )
    # The seed climbed climb_m after every contact. Backed off along its stroke, the arm's swing to its
    # raised pose often clears any roof through the contact point without a climb (model.swing).
    short_lift: bool = Field(
        default=True,
        description="back off along the stroke and climb only as far as the swing needs (at most "
        "climb_m); before the 3-D shift straight back to the stroke start. false: the seed's climb_m",
    )
    retreat_m: float = Field(
        default=0.08, ge=0.0, le=0.3, description="back along the stroke before the swing [m]"
    )
    swing_max_incline_deg: float = Field(
        default=45.0, gt=0.0, le=75.0, description="the steepest roof the swing keeps clear of [deg]"
    )
    swing_margin_m: float = Field(
        default=0.05,
        ge=0.0,
        le=0.5,
        description="the swing's clearance above that roof, besides the end-effector's radius [m]",
    )
