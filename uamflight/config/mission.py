"""Mission and pipeline parameters (config/mission.yaml): seed-system values as defaults."""

from __future__ import annotations

import math
from typing import Annotated, Literal, Self

from pydantic import Field, model_validator

from uamflight.config.base import Strict, Vec3
from uamflight.config.load_detector import LoadDetectorConfig
from uamflight.config.probing import AfterContactConfig, ProbingConfig, SearchConfig

Axis = Literal["x", "y", "z"]
# A joint compliance [rad/N m]: 0.5 is 29 deg per N m, far beyond any arm that holds its pose.
Compliance = Annotated[float, Field(ge=0.0, le=0.5, allow_inf_nan=False)]
Compliance3 = tuple[Compliance, Compliance, Compliance]


class MotorLagConfig(Strict):
    enabled: bool = Field(default=True, description="filter commanded thrusts through a first-order lag")
    time_constant_s: float = Field(default=0.04, gt=0.0, le=0.5, description="motor time constant [s]")


class BiasCalibrationConfig(Strict):
    enabled: bool = Field(default=True, description="subtract the residual averaged in a held pose")
    window_s: float = Field(default=1.0, gt=0.0, le=30.0, description="averaging window [s]")


class ObserverConfig(Strict):
    """Momentum-based external torque observer (notes A2)."""

    gain_rad_s: float = Field(default=10.0, gt=0.0, le=200.0, description="observer bandwidth K [rad/s]")
    motor_lag: MotorLagConfig = MotorLagConfig()
    arm_compensation: bool = Field(default=True, description="CoM shift and arm momentum from joints")
    bias_calibration: BiasCalibrationConfig = BiasCalibrationConfig()
    max_gap_s: float = Field(
        default=0.1, gt=0.0, le=5.0, description="longer gyro gaps restart the momentum reference [s]"
    )


class DetectorConfig(Strict):
    """Contact detector on the observer residual."""

    axes: tuple[Axis, ...] = Field(default=("x",), min_length=1, max_length=3, description="watched axes")
    mode: Literal["per_axis", "norm"] = Field(
        default="per_axis", description="threshold each axis or the norm"
    )
    threshold_nm: float = Field(default=0.4, gt=0.0, le=20.0, description="torque threshold [N m]")
    hysteresis_nm: float = Field(
        default=0.1, ge=0.0, le=10.0, description="release below threshold - this [N m]"
    )
    min_duration_s: float = Field(default=0.01, ge=0.0, le=1.0, description="time above threshold [s]")
    refractory_s: float = Field(default=1.2, ge=0.0, le=10.0, description="dead time after a contact [s]")
    # The seed's contact filter (its launch file): an EWMA with alpha per tick of a fixed-rate loop, here
    # the equivalent first-order low-pass T = -1 / (rate ln(1 - alpha)) applied at the residual's own
    # sample times, so the detector (and confirmer) see the seed's lag at any IMU rate.
    ewma_alpha: float = Field(
        default=0.0, ge=0.0, le=1.0, description="EWMA weight of a new residual sample [-]; 0 = off, 1 = none"
    )
    ewma_rate_hz: float = Field(
        default=100.0, gt=0.0, le=2000.0, description="loop rate the EWMA weight is meant at [Hz]"
    )

    @property
    def ewma_time_constant_s(self) -> float:
        """The EWMA as a first-order time constant [s]; 0 when off (alpha 0) or a pass-through (alpha 1)."""
        if self.ewma_alpha <= 0.0 or self.ewma_alpha >= 1.0:
            return 0.0
        return -1.0 / (self.ewma_rate_hz * math.log(1.0 - self.ewma_alpha))

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.hysteresis_nm >= self.threshold_nm:
            raise ValueError("hysteresis_nm must be below threshold_nm")
        if len(set(self.axes)) != len(self.axes):
            raise ValueError("axes must not repeat")
        return self


class GyroFilterConfig(Strict):
    """Rate-step filter on the gyro samples the observer sees: one-sample spikes are dropped.

    The real hover log's sample-to-sample noise is 0.02-0.06 rad/s; 1 rad/s per 4 ms sample is 250 rad/s^2,
    beyond what this vehicle's rotors can do. Outlying samples that agree with each other are a real step
    (a bias jump): the last of them becomes the new reference.
    """

    max_step_rad_s: float = Field(
        default=1.0, ge=0.0, le=50.0, description="drop a sample further off the last kept one [rad/s]; 0 off"
    )
    rereference_after_samples: int = Field(
        default=3, ge=2, le=100, description="this many agreeing outlying samples are a real step [samples]"
    )


class LocalizationConfig(Strict):
    angle_gate_deg: float = Field(default=45.0, gt=0.0, le=180.0, description="max angle torque vs arm [deg]")
    still_speed_m_s: float = Field(default=0.005, ge=0.0, le=1.0, description="below: use probing direction")
    min_point_separation_m: float = Field(
        default=0.01, ge=0.0, le=1.0, description="reject closer points [m]"
    )
    # The seed published the servo state at 25 Hz: the observer's arm terms and the joints a contact is
    # localized with are the latest sample of that rate. None: every joint sample, as it arrives.
    joint_state_rate_hz: float | None = Field(
        default=None, gt=0.0, le=1000.0, description="joint samples used, decimated to this rate [Hz]"
    )


class PlaneUncertaintyConfig(Strict):
    """One standard deviation of each error source the plane's 95 % interval propagates.

    The defaults are the typical values of docs/sim-fidelity.md (sim/scenarios/hardware.yaml): joint zero
    error 1 deg std (power-up homing), level bias 0.5 deg, mocap misalignment 1 deg (yaw is what EKF2
    fuses), mocap 1 mm noise plus 15 ms latency at a probing drift of about 0.05 m/s (0.75 mm). The
    deflection the encoders do not see (printed/belt stage backlash 0.5 deg play, stage compliance
    0.5 deg/N m and link flex under the contact load) is an ASSUMPTION of 0.3 deg per joint and contact.
    """

    # Once per flight and joint: shared by every contact of that arm.
    joint_zero_std_deg: float = Field(default=1.0, ge=0.0, le=10.0, description="joint zero error [deg]")
    # Per contact and joint: independent between contacts.
    joint_deflection_std_deg: float = Field(
        default=0.3, ge=0.0, le=10.0, description="unseen joint deflection at a contact [deg]"
    )
    # Once per flight: the same attitude error places every contact.
    level_std_deg: float = Field(default=0.5, ge=0.0, le=10.0, description="roll and pitch bias [deg]")
    yaw_std_deg: float = Field(default=1.0, ge=0.0, le=20.0, description="yaw misalignment [deg]")
    # Per contact: mocap noise and the latency at the vehicle's drift while it probes.
    position_std_m: float = Field(default=0.0015, ge=0.0, le=0.1, description="vehicle position error [m]")
    # Per contact: the roof's surface off its mean plane where the end-effector rests (sheet profile,
    # shingle steps). The roof is not known in advance: the prior is the height std at a random point of
    # the typical profiles of docs/sim-fidelity.md (corrugated 6 mm, trapezoidal 14 mm, shingle 3 mm). With
    # more contacts than the fit needs, the residuals update it (the prior counts as this many residual
    # degrees of freedom), so a flat roof probed N times earns a narrower interval.
    roughness_std_m: float = Field(
        default=0.008, ge=0.0, le=0.1, description="roof surface off its mean plane, prior [m]"
    )
    roughness_prior_dof: float = Field(
        default=2.0, gt=0.0, le=100.0, description="weight of that prior against the residuals [dof]"
    )
    # The roughness variance is estimated on that prior's and the residuals' dof: student_t takes its
    # quantile (Welch-Satterthwaite, model.student_t); normal takes 1.96 as if it were known (an ablation).
    quantile: Literal["student_t", "normal"] = Field(
        default="student_t", description="the interval's quantile for the estimated roughness"
    )


class SurfaceConfig(Strict):
    max_residual_m: float = Field(default=0.02, gt=0.0, le=1.0, description="max RMS fit residual [m]")
    # world_points: each contact placed in the world with the full pose of its own sample (ours).
    # yaw_only_body_points: the seed's planner, body-frame contact points rotated to the world by the
    # heading at planning time only; the roll and pitch at each contact and the vehicle's motion between
    # contacts are ignored (notes/hardware-errors.md 0.2). A baseline, not a method to fly.
    planner_frame: Literal["world_points", "yaw_only_body_points"] = Field(
        default="world_points", description="frame the plane is fitted in"
    )
    uncertainty: PlaneUncertaintyConfig = Field(default_factory=PlaneUncertaintyConfig)
    # The IMU's level residual (0.2-2 deg, notes/hardware-errors.md row 4e) turns every contact point about
    # the vehicle. Where the take-off pad is level, the attitude estimate's roll and pitch averaged on it
    # before take-off are that residual (plus the stance's own tilt), and are taken out of every attitude
    # the contacts and the plane use.
    level_from_ground: bool = Field(
        default=False, description="take the level bias from the pad before take-off (the pad is level)"
    )
    level_window_s: float = Field(default=1.0, gt=0.0, le=10.0, description="averaging window on the pad [s]")
    # With 5 or more contacts one that lies off the plane the others define is seen (model.robust_plane):
    # its distance to that plane, over the std the error sources give it, above this -> left out.
    # Joint compliance the encoders do not see (a reduction stage beyond the servo; a link's bending as an
    # elbow compliance, its flex / L3^2), per arm and joint: the contact points are corrected for it under
    # the contact force (model.deflection). Measured on the bench (a weight on the end-effector, a dial
    # gauge on the link, the servo holding); 0: no correction.
    unseen_compliance_rad_per_nm: dict[Literal["right", "left"], Compliance3] = Field(
        default={"right": (0.0, 0.0, 0.0), "left": (0.0, 0.0, 0.0)},
        description="unseen joint compliance per arm and joint [rad/N m]",
    )
    outlier_sigma: float = Field(
        default=4.0, ge=2.0, le=20.0, description="leave out a contact this many std off the others' plane"
    )


class LandingConfig(Strict):
    approach_height_m: float = Field(
        default=1.0, gt=0.0, le=10.0, description="approach point above centroid"
    )
    heading: Literal["downhill", "uphill"] = Field(default="downhill", description="which way the nose faces")
    ee_forward_m: float = Field(default=0.18, ge=-1.0, le=1.0, description="end-effector body x [m]")
    ee_lateral_m: float = Field(default=0.45, gt=0.0, le=1.5, description="end-effector |body y| [m]")
    ee_forward_reach_m: float = Field(default=0.18, ge=0.0, le=1.0, description="pivot -> end-effector x [m]")
    max_incline_deg: float = Field(default=35.0, gt=0.0, le=60.0, description="refuse steeper roofs [deg]")
    min_contacts: int = Field(default=2, ge=2, le=10, description="refuse with fewer contacts")
    # The landing waits for confidence: while the incline's 95 % half-width is wider, the mission probes
    # more (probing.max_contacts is the budget; probing.refine_to_ci95_deg may aim narrower), then refuses
    # (reason plane_uncertain). None: land on the first plane the contacts give (the seed's rule).
    max_incline_ci95_deg: float | None = Field(
        default=None, gt=0.0, le=30.0, description="refuse a wider incline interval [deg]"
    )
    descend_speed_m_s: float = Field(default=0.1, gt=0.0, le=1.0, description="final descent speed [m/s]")
    # The planned landing knows where the roof is (the plane and its interval): the seed descended the
    # whole approach height at descend_speed_m_s; faster down to slow_above_touchdown_m above the planned
    # touchdown, then at descend_speed_m_s. A landing on unknown ground (home, in place) stays slow.
    fast_descend_speed_m_s: float = Field(
        default=0.3, gt=0.0, le=1.0, description="descent speed down to slow_above_touchdown_m [m/s]"
    )
    slow_above_touchdown_m: float = Field(
        default=0.3, ge=0.1, le=5.0, description="descend slowly from this far above the touchdown [m]"
    )
    # The arms swing to their landing pose on the align's last leg, over the centroid at or above the
    # approach point (every chain point >= 0.55 m over any roof the planner accepts: tests/model/
    # test_swing.py); false: once the vehicle holds the approach point, as the seed did.
    set_arms_in_flight: bool = Field(
        default=True, description="move the arms to the landing pose during the align flight"
    )
    ee_forward_min_m: float = Field(
        default=0.05, ge=-1.0, le=1.0, description="smallest end-effector x tried when IK fails [m]"
    )
    ee_forward_step_m: float = Field(
        default=0.01, gt=0.0, le=0.2, description="x decrement of that search [m]"
    )


DEFAULT_ABOVE_ROOF_M = 0.8


class ApproachConfig(Strict):
    probe_start_ned_m: Vec3 = Field(default=(1.0, 0.0, -1.5), description="probing start, world NED [m]")
    yaw_deg: float = Field(default=0.0, ge=-360.0, le=360.0, description="heading while probing [deg]")
    # Where the roof's place is known (the SITL's scenarios) the probing start is put this high above its
    # centre instead of probe_start_ned_m. 0.8 m clears a 45 deg roof with the probing pose (0.52 m at the
    # uphill end-effector); the search pattern comes down from there.
    above_roof_m: float = Field(
        default=DEFAULT_ABOVE_ROOF_M,
        ge=0.1,
        le=3.0,
        description="probing start above a known roof's centre [m]",
    )
    arms_out: Literal["at_start", "before_crossing"] = Field(
        default="at_start",
        description="where the arms go to their stroke starts: at the probing start (unfolded to the "
        "probing pose on the way across), or above the take-off point before flying across to it (the "
        "seed's order)",
    )


class Mode3DConfig(Strict):
    enabled: Literal["auto", "on", "off"] = Field(default="auto", description="gather a third contact")
    shift_m: float = Field(default=0.25, gt=0.0, le=2.0, description="body-x shift for the third probe [m]")


class GeofenceConfig(Strict):
    min_ned_m: Vec3 = Field(default=(-3.0, -3.0, -3.0), description="lower corner, world NED [m]")
    max_ned_m: Vec3 = Field(default=(3.0, 3.0, 0.5), description="upper corner, world NED [m]")

    @model_validator(mode="after")
    def _box(self) -> Self:
        for i in range(3):
            if self.min_ned_m[i] >= self.max_ned_m[i]:
                raise ValueError(f"min_ned_m[{i}] must be below max_ned_m[{i}]")
        return self


class TimeoutsConfig(Strict):
    """Upper bound of every phase [s]; a phase that runs out aborts into the failsafe."""

    preflight_s: float = Field(default=30.0, gt=0.0, le=600.0)
    takeoff_s: float = Field(default=20.0, gt=0.0, le=600.0)
    approach_s: float = Field(default=30.0, gt=0.0, le=600.0)
    probe_s: float = Field(default=300.0, gt=0.0, le=1800.0)
    plan_s: float = Field(default=5.0, gt=0.0, le=600.0)
    align_s: float = Field(default=30.0, gt=0.0, le=600.0)
    set_arms_s: float = Field(default=30.0, gt=0.0, le=600.0)
    land_s: float = Field(default=60.0, gt=0.0, le=600.0)
    # The operator's gate; up to 4 h because a soak of the service hovers there (issue #21).
    confirmation_s: float = Field(default=120.0, gt=0.0, le=14_400.0, description="operator gate [s]")
    setpoint_tolerance_m: float = Field(default=0.05, gt=0.0, le=1.0, description="'reached' radius [m]")


class FailsafeConfig(Strict):
    action: Literal["land_in_place", "return_and_land"] = Field(default="land_in_place")
    hold_s: float = Field(default=2.0, ge=0.0, le=60.0, description="hold before the failsafe landing [s]")


class BatteryConfig(Strict):
    # A 6S pack at 20 % still flies the ~1 min home-and-land with margin; below that PX4's own failsafe
    # would take over in the middle of a probe.
    min_remaining: float = Field(
        default=0.2, ge=0.0, le=0.9, description="abort and fly home below this charge [0..1]; 0 = never"
    )


class MissionConfig(Strict):
    takeoff_altitude_m: float = Field(default=1.1, gt=0.2, le=20.0, description="take-off altitude [m]")
    approach: ApproachConfig = ApproachConfig()
    probing: ProbingConfig = ProbingConfig()
    search: SearchConfig = SearchConfig()
    after_contact: AfterContactConfig = AfterContactConfig()
    mode_3d: Mode3DConfig = Mode3DConfig()
    observer: ObserverConfig = ObserverConfig()
    gyro_filter: GyroFilterConfig = GyroFilterConfig()
    detector: DetectorConfig = DetectorConfig()
    load_detector: LoadDetectorConfig = LoadDetectorConfig()
    localization: LocalizationConfig = LocalizationConfig()
    surface: SurfaceConfig = SurfaceConfig()
    landing: LandingConfig = LandingConfig()
    geofence: GeofenceConfig = GeofenceConfig()
    timeouts: TimeoutsConfig = TimeoutsConfig()
    failsafe: FailsafeConfig = FailsafeConfig()
    battery: BatteryConfig = BatteryConfig()
    require_confirmation: bool = Field(default=False, description="operator gate before landing")

    @model_validator(mode="after")
    def _confirm_within_refractory(self) -> Self:
        # The pipeline confirms one event at a time: the detector must stay deaf for the whole window.
        if self.probing.confirm_s > self.detector.refractory_s:
            raise ValueError("probing.confirm_s must not exceed detector.refractory_s")
        return self
