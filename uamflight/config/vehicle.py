"""Vehicle description: body, rotors, thrust model, landing gear, the two 3R arms and their servos.

Numbers default to the paper's vehicle as flown (shared notes/seed-system.md); config/vehicle.yaml
states each value with its unit and source.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Self

from pydantic import Field, model_validator

from uamflight.config.base import Strict, Vec3

ArmSide = Literal["right", "left"]
ARM_SIDES: tuple[ArmSide, ArmSide] = ("right", "left")

Length = Annotated[float, Field(gt=0.0, le=2.0, description="link length [m]")]
LinkMass = Annotated[float, Field(ge=0.0, le=5.0, description="link mass [kg]")]


class JointLimit(Strict):
    """Limits of one joint in the authors' joint convention [rad]."""

    min_rad: float = Field(ge=-2 * math.pi, le=2 * math.pi, description="lower limit [rad]")
    max_rad: float = Field(ge=-2 * math.pi, le=2 * math.pi, description="upper limit [rad]")

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if self.min_rad >= self.max_rad:
            raise ValueError(f"min_rad ({self.min_rad}) must be below max_rad ({self.max_rad})")
        return self


class ServoConfig(Strict):
    """One Feetech servo driving one joint: joint = offset + direction * servo_angle / gear_ratio."""

    id: int = Field(ge=0, le=253, description="bus ID (254 is broadcast)")
    gear_ratio: float = Field(gt=0.0, le=100.0, description="servo turns per joint turn [-]")
    direction: Literal[-1, 1] = Field(description="sign between servo and joint rotation [-]")
    offset_rad: float = Field(ge=-2 * math.pi, le=2 * math.pi, description="joint angle at servo zero [rad]")
    model: str = Field(default="STS3215", min_length=2, max_length=32, description="servo model name")
    # The load channel turns Present_Current into torque with it (datasheet stall torque / stall current;
    # the STS3215 at 12 V: 1.9 N m / 2.7 A). A wrong value scales the load estimate, it does not bias it.
    torque_per_amp_nm_a: float = Field(
        default=0.70, gt=0.0, le=10.0, description="servo-shaft torque per ampere of motor current [N m/A]"
    )


class ArmConfig(Strict):
    """A 3R arm: q1 pivot about body x, q2 out of plane, q3 elbow (authors' convention, q = 0 is up)."""

    link_lengths_m: tuple[Length, Length, Length] = Field(description="L1, L2, L3 [m]")
    link_masses_kg: tuple[LinkMass, LinkMass, LinkMass] = Field(description="link masses [kg]")
    pivot_body_m: Vec3 = Field(default=(0.0, 0.0, 0.0), description="pivot point in the body frame [m]")
    q1: JointLimit
    q2: JointLimit
    q3: JointLimit
    servos: tuple[ServoConfig, ServoConfig, ServoConfig] = Field(description="servos of q1, q2, q3")
    max_joint_speed_rad_s: float = Field(
        default=0.8, gt=0.0, le=10.0, description="joint speed limit: what its servos reach loaded [rad/s]"
    )
    end_effector_radius_m: float = Field(default=0.02, gt=0.0, le=0.2, description="contact sphere [m]")
    stowed_q_rad: tuple[float, float, float] = Field(description="pose on the ground and in transit [rad]")
    calibration_q_rad: tuple[float, float, float] | None = Field(
        default=None,
        description="reference pose of `uamflight servo calibrate --pose calibration` (a jig or the "
        "mechanical stops), within the joint limits [rad]; unset: calibrate against stowed_q_rad",
    )

    @property
    def limits(self) -> tuple[JointLimit, JointLimit, JointLimit]:
        return (self.q1, self.q2, self.q3)

    @property
    def reach_m(self) -> float:
        return float(sum(self.link_lengths_m))

    @model_validator(mode="after")
    def _stowed_within_limits(self) -> Self:
        for i, (q, lim) in enumerate(zip(self.stowed_q_rad, self.limits, strict=True)):
            if not lim.min_rad <= q <= lim.max_rad:
                raise ValueError(f"stowed_q_rad[{i}] = {q} is outside q{i + 1} limits")
        for i, (q, lim) in enumerate(zip(self.calibration_q_rad or (), self.limits, strict=False)):
            if not lim.min_rad <= q <= lim.max_rad:
                raise ValueError(f"calibration_q_rad[{i}] = {q} is outside q{i + 1} limits")
        return self


class RotorConfig(Strict):
    """One rotor: hub position, spin direction, and tangential tilt that adds yaw authority."""

    position_body_m: Vec3 = Field(description="hub position relative to the CoM, body FRD [m]")
    spin: Literal["cw", "ccw"] = Field(description="rotation seen from above; ccw gives +yaw drag torque")
    tilt_deg: float = Field(default=0.0, ge=0.0, le=30.0, description="tangential tilt of the thrust [deg]")


class ThrustModel(Strict):
    """How normalized motor commands (0..1, PX4 actuator_motors) become thrust and drag torque."""

    kind: Literal["linear", "quadratic"] = Field(default="linear", description="thrust vs command")
    thrust_per_command_n: float = Field(gt=0.0, le=500.0, description="thrust at command 1 [N]")
    drag_torque_per_thrust_m: float = Field(ge=0.0, le=0.2, description="rotor drag torque / thrust [m]")
    motor_time_constant_s: float = Field(ge=0.0, le=0.5, description="first-order motor lag [s]")
    kf_n_s2_rad2: float = Field(default=1.3e-5, gt=0.0, le=1.0, description="kF, thrust = kF w^2 [N s^2]")
    max_rotor_speed_rad_s: float = Field(default=1270.0, gt=0.0, le=1e4, description="w at command 1 [rad/s]")


class LandingGearConfig(Strict):
    """Rear landing legs: the vehicle lands on them and on the two end-effectors with a level body."""

    leg_height_m: float = Field(gt=0.0, le=1.0, description="leg foot below the body origin [m]")
    leg_to_pivot_m: float = Field(gt=0.0, le=1.0, description="horizontal rear legs -> arm pivot [m]")
    feet_body_m: tuple[Vec3, ...] = Field(min_length=1, max_length=4, description="foot points, body FRD [m]")
    foot_radius_m: float = Field(default=0.01, gt=0.0, le=0.1, description="contact sphere of a foot [m]")


class BodyShape(Strict):
    """Collision box of the central body [m]."""

    length_m: float = Field(gt=0.0, le=3.0)
    width_m: float = Field(gt=0.0, le=3.0)
    height_m: float = Field(gt=0.0, le=1.0)


class VehicleConfig(Strict):
    """The whole vehicle; `arms['right']` and `arms['left']` feed `uamflight.model.arm`."""

    name: str = Field(default="uam", min_length=1, max_length=64)
    body_mass_kg: float = Field(gt=0.0, le=50.0, description="mass without the arm links [kg]")
    inertia_kg_m2: tuple[Vec3, Vec3, Vec3] = Field(description="inertia about the CoM, body axes [kg m^2]")
    com_offset_body_m: Vec3 = Field(default=(0.0, 0.0, 0.0), description="CoM error vs the body origin [m]")
    body: BodyShape
    rotors: tuple[RotorConfig, ...] = Field(min_length=3, max_length=12)
    thrust: ThrustModel
    landing_gear: LandingGearConfig
    arms: dict[ArmSide, ArmConfig]
    pivot_separation_min_rad: float = Field(
        default=1.3, ge=0.0, le=math.pi, description="|q1_r - q1_l| [rad]"
    )

    @property
    def arm_mass_kg(self) -> float:
        return float(sum(sum(a.link_masses_kg) for a in self.arms.values()))

    @property
    def total_mass_kg(self) -> float:
        return self.body_mass_kg + self.arm_mass_kg

    @model_validator(mode="after")
    def _check(self) -> Self:
        if set(self.arms) != set(ARM_SIDES):
            raise ValueError("arms must define exactly 'right' and 'left'")
        ids = [s.id for a in self.arms.values() for s in a.servos]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ValueError(f"duplicate servo IDs {dup}: every servo on the bus needs its own ID")
        inertia = self.inertia_kg_m2
        for i in range(3):
            if inertia[i][i] <= 0.0:
                raise ValueError(f"inertia_kg_m2[{i}][{i}] must be positive")
            for j in range(3):
                if abs(inertia[i][j] - inertia[j][i]) > 1e-9:
                    raise ValueError("inertia_kg_m2 must be symmetric")
        return self
