"""The scenario's `hardware:` and `roof.profile:` sections: the real vehicle's error sources, off by default.

Each field is one error source of docs/sim-fidelity.md (sources and cited ranges there); the bounds below
are validity limits a little beyond the widest cited range, not the typical values (those are in
sim/scenarios/hardware.yaml). Angles in degrees at this edge only. The models that use these numbers:
sim/hardware.py, sim/roof_profile.py.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from uamflight.config.base import Strict

Deg5 = Annotated[float, Field(ge=-5.0, le=5.0, allow_inf_nan=False)]
ProfileKind = Literal["flat", "corrugated", "trapezoidal", "shingle"]


class HardwareConfig(Strict):
    """What the real arms, servos and autopilot add to the ideal simulator (zero: the ideal one)."""

    joint_zero_offset_deg_std: float = Field(
        default=0.0, ge=0.0, le=5.0, description="per-joint zero error std, drawn once per run [deg]"
    )
    servo_backlash_deg: float = Field(
        default=0.0, ge=0.0, le=3.0, description="gear-train play inside the servo, at its output [deg]"
    )
    servo_compliance_deg_per_nm: float = Field(
        default=0.0, ge=0.0, le=5.0, description="position-loop compliance at the servo output [deg/(N m)]"
    )
    ext_stage_backlash_deg: float = Field(
        default=0.0, ge=0.0, le=3.0, description="play of the external gear/belt stage, at the joint [deg]"
    )
    ext_stage_compliance_deg_per_nm: float = Field(
        default=0.0, ge=0.0, le=5.0, description="external stage compliance, at the joint [deg/(N m)]"
    )
    link_flex_m_per_n: float = Field(
        default=0.0, ge=0.0, le=0.005, description="tip deflection per newton of contact force [m/N]"
    )
    joint_state_latency_s: float = Field(
        default=0.0, ge=0.0, le=0.2, description="age of the joint state the app receives [s]"
    )
    servo_current_noise_a: float = Field(
        default=0.0, ge=0.0, le=0.5, description="extra current noise std, on top of noise.current_a [A]"
    )
    servo_current_lsb_a: float = Field(
        default=0.0, ge=0.0, le=0.1, description="current resolution of the bus (0: none) [A]"
    )
    mocap_latency_s: float = Field(
        default=0.0, ge=0.0, le=0.1, description="age of the mocap position the estimate uses [s]"
    )
    mocap_misalignment_deg: tuple[Deg5, Deg5, Deg5] = Field(
        default=(0.0, 0.0, 0.0), description="mocap rigid body vs body frame, roll pitch yaw [deg]"
    )
    level_bias_deg: tuple[Deg5, Deg5] = Field(
        default=(0.0, 0.0), description="autopilot level (IMU mount) residual, roll pitch [deg]"
    )

    @property
    def any(self) -> bool:
        return self != HardwareConfig()


class RoofProfile(Strict):
    """The roof's surface about its mean plane; amplitude and wavelength None: the kind's typical ones."""

    kind: ProfileKind = Field(default="flat", description="flat, corrugated, trapezoidal or shingle")
    amplitude_m: float | None = Field(
        default=None, ge=0.0, le=0.1, description="crest-to-valley depth (shingle: step height) [m]"
    )
    wavelength_m: float | None = Field(
        default=None, gt=0.01, le=1.0, description="crest spacing (shingle: course exposure) [m]"
    )
