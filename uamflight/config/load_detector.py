"""The servo-load contact channel's parameters (`load_detector:` in mission.yaml; issue #18)."""

from __future__ import annotations

from typing import Literal, Self

from pydantic import Field, model_validator

from uamflight.config.base import Strict


class LoadDetectorConfig(Strict):
    """Contact from the probing arm's servo currents: the force its end-effector meets against the stroke.

    Each stroke learns the arm's load in free air first (`bias_window_s`, after `settle_s` of the stroke's
    start-up); from then on the joint torques the currents give, less the arm's own weight and that
    learned bias, are the end-effector's external force. A contact is that force pushing back along the
    stroke above `threshold_n` for `min_samples` bus samples in a row; it is confirmed when it stays for
    `confirm_s` and the body torque residual agrees with it (unless the gyro is silent).
    """

    enabled: bool = Field(default=True, description="listen to the servo currents while probing")
    threshold_n: float = Field(default=0.4, gt=0.0, le=20.0, description="push-back force threshold [N]")
    hysteresis_n: float = Field(
        default=0.15, ge=0.0, le=10.0, description="release below threshold - this [N]"
    )
    average_samples: int = Field(
        default=4, ge=1, le=50, description="the force is the mean of this many bus samples [-]"
    )
    min_samples: int = Field(default=3, ge=1, le=50, description="bus samples in a row above threshold [-]")
    settle_s: float = Field(
        default=0.1, ge=0.0, le=2.0, description="start-up of a stroke not used for the bias [s]"
    )
    bias_window_s: float = Field(
        default=0.2, gt=0.0, le=2.0, description="free-air load learned at a stroke's start [s]"
    )
    baseline_time_constant_s: float = Field(
        default=2.0, ge=0.0, le=60.0, description="slow tracking of the free-air load while quiet; 0 off [s]"
    )
    max_bias_n: float = Field(
        default=2.0,
        gt=0.0,
        le=50.0,
        description="a free-air load this far from the weight model is a bad current: channel off [N]",
    )
    stuck_current_a: float = Field(
        default=0.05,
        ge=0.0,
        le=2.0,
        description="exactly 0 A where the model expects more than this is a dead reading [A]",
    )
    inertia: Literal["off", "angular", "full"] = Field(
        default="full",
        description="the vehicle's motion in the arm's load model: off, its angular acceleration (from the "
        "gyro), or that and its linear acceleration (from the estimate's velocity)",
    )
    accel_time_constant_s: float = Field(
        default=0.03, gt=0.0, le=1.0, description="low-pass of the differentiated gyro and velocity [s]"
    )
    confirm_s: float = Field(default=0.25, ge=0.0, le=2.0, description="the force must stay this long [s]")
    confirm_fraction: float = Field(
        default=0.5, ge=0.0, le=1.0, description="mean force at the window's end / threshold, at least [-]"
    )
    confirm_peak_ratio: float = Field(
        default=0.3, ge=0.0, le=1.0, description="mean force at the window's end / its peak, at least [-]"
    )
    torque_agreement: float = Field(
        default=0.25,
        ge=0.0,
        le=1.0,
        description="body residual along the force's expected moment / that moment's size, at least [-]",
    )
    torque_agreement_min_nm: float = Field(
        default=0.0,
        ge=0.0,
        le=5.0,
        description="an expected moment smaller than this is not cross-checked with the body residual [N m]",
    )

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.hysteresis_n >= self.threshold_n:
            raise ValueError("hysteresis_n must be below threshold_n")
        return self
