"""What the simulated world looks like: roof, start, noise, model mismatch, rates (YAML in sim/scenarios/).

Frames: world NED (x north, y east, z down), the ground plane at z = 0; angles in degrees at this edge
only. The simulated vehicle is the app's `VehicleConfig` changed by the `mismatch` knobs, so the app's
models (observer, allocation) are never exactly right, as on the real vehicle.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Self

from pydantic import Field, model_validator

from uamflight.config.base import Strict, Vec3
from uamflight.config.loader import load_model, shipped_dir
from uamflight_sim.scenario.hardware import HardwareConfig, RoofProfile

#: sim/scenarios/, shipped in the package as `uamflight_sim/scenarios`.
SCENARIO_DIR = shipped_dir("uamflight_sim", "scenarios")


class RoofConfig(Strict):
    """A flat roof panel: a tilted box whose top surface centre is `center_ned_m`."""

    present: bool = Field(default=True, description="False: ground only")
    incline_deg: float = Field(default=20.6, ge=0.0, le=60.0, description="slope against horizontal [deg]")
    heading_deg: float = Field(
        default=90.0, ge=-360.0, le=360.0, description="downhill direction, clockwise from north [deg]"
    )
    center_ned_m: Vec3 = Field(default=(2.0, 0.0, -0.8), description="top-surface centre, world NED [m]")
    size_m: tuple[float, float] = Field(
        # 2 x 2 m at 2 m north: clear of the take-off point (0, 0) for any heading (half-diagonal 1.41 m).
        default=(2.0, 2.0),
        description="along-slope, across-slope extent of the top surface [m]",
    )
    thickness_m: float = Field(default=0.1, gt=0.0, le=2.0, description="box thickness [m]")
    friction: float = Field(
        default=1.0,
        gt=0.0,
        le=3.0,
        description="effective Coulomb friction vehicle-roof (the vehicle side is 1) [-]",
    )
    profile: RoofProfile = Field(
        default=RoofProfile(), description="surface about the plane above (the truth is that mean plane)"
    )

    @model_validator(mode="after")
    def _size(self) -> Self:
        if not all(0.05 <= s <= 50.0 for s in self.size_m):
            raise ValueError("size_m entries must be within 0.05..50 m")
        return self


class NoiseConfig(Strict):
    """Sensor noise (one seeded generator draws all of it)."""

    gyro_noise_rad_s: tuple[float, float, float] = Field(
        default=(0.033, 0.055, 0.021),
        description="white gyro noise std per sample, x y z [rad/s] (real hover log, sample-to-sample)",
    )
    gyro_bias_rad_s: float = Field(default=0.002, ge=0.0, le=1.0, description="initial bias std [rad/s]")
    gyro_bias_walk_rad_s2: float = Field(
        default=1e-4, ge=0.0, le=1.0, description="bias random walk [rad/s per sqrt(s)]"
    )
    mocap_position_m: float = Field(default=0.001, ge=0.0, le=0.1, description="position noise std [m]")
    velocity_m_s: float = Field(
        default=0.005, ge=0.0, le=1.0, description="velocity estimate noise std [m/s]"
    )
    attitude_rad: float = Field(
        default=0.001, ge=0.0, le=0.1, description="attitude estimate noise std [rad]"
    )
    disturbance_torque_nm: tuple[float, float, float] = Field(
        default=(0.06, 0.06, 0.01),
        description="std of a random body torque (turbulence, prop imbalance), x y z [N m]",
    )
    disturbance_bandwidth_hz: float = Field(
        default=2.0, gt=0.0, le=100.0, description="corner of the disturbance's first-order spectrum [Hz]"
    )
    joint_position_counts: float = Field(
        default=1.0, ge=0.0, le=100.0, description="servo position noise std [servo counts of 4096/rev]"
    )
    current_a: float = Field(default=0.01, ge=0.0, le=5.0, description="servo current noise std [A]")

    @model_validator(mode="after")
    def _nonneg(self) -> Self:
        if min(*self.gyro_noise_rad_s, *self.disturbance_torque_nm) < 0.0:
            raise ValueError("noise std values must be >= 0")
        if max(*self.gyro_noise_rad_s) > 5.0 or max(*self.disturbance_torque_nm) > 10.0:
            raise ValueError("noise std values are implausibly large")
        return self


class MismatchConfig(Strict):
    """How the simulated vehicle differs from the app's VehicleConfig (1.0 / 0 = identical)."""

    inertia_scale: float = Field(default=1.0, ge=0.5, le=2.0, description="body inertia factor [-]")
    com_offset_body_m: Vec3 = Field(default=(0.0, 0.0, 0.0), description="extra body CoM offset, FRD [m]")
    thrust_scale: float = Field(default=1.0, ge=0.5, le=1.5, description="thrust per command factor [-]")
    motor_time_constant_s: float | None = Field(
        default=None, ge=0.0, le=0.5, description="true motor lag; None: the config's [s]"
    )
    link_mass_scale: float = Field(default=1.0, ge=0.5, le=2.0, description="arm link mass factor [-]")
    body_mass_scale: float = Field(default=1.0, ge=0.5, le=2.0, description="body mass factor [-]")

    @model_validator(mode="after")
    def _com(self) -> Self:
        if max(abs(c) for c in self.com_offset_body_m) > 0.1:
            raise ValueError("com_offset_body_m entries must be within +-0.1 m")
        return self


class StartConfig(Strict):
    position_ned_m: tuple[float, float] = Field(default=(0.0, 0.0), description="start north, east [m]")
    yaw_deg: float = Field(default=0.0, ge=-360.0, le=360.0, description="start heading [deg]")

    @model_validator(mode="after")
    def _box(self) -> Self:
        if max(abs(c) for c in self.position_ned_m) > 100.0:
            raise ValueError("position_ned_m must be within +-100 m")
        return self


# --- fault injection (all off by default; see plant/faults.py and docs/reliability.md) --------------------

SimTime = Annotated[float, Field(ge=0.0, le=36000.0, description="sim time [s]")]
Newton = Annotated[float, Field(ge=-100.0, le=100.0, allow_inf_nan=False)]
NewtonMeter = Annotated[float, Field(ge=-20.0, le=20.0, allow_inf_nan=False)]
RadPerS = Annotated[float, Field(ge=-2.0, le=2.0, allow_inf_nan=False)]


class ServoBusFaults(Strict):
    """The servo bus as FeetechArms sees it: per-attempt timeouts and corrupted replies, one dead servo."""

    timeout_rate: float = Field(default=0.0, ge=0.0, le=1.0, description="P(an attempt times out) [-]")
    corrupt_rate: float = Field(default=0.0, ge=0.0, le=1.0, description="P(a reply has a bad checksum) [-]")
    retries: int = Field(default=2, ge=0, le=10, description="bus retries per cycle (FeetechArmsConfig)")
    dead_servo_id: int | None = Field(default=None, ge=0, le=253, description="this servo dies [bus ID]")
    dead_at_s: SimTime = 0.0


class CurrentFaults(Strict):
    """The servos' Present_Current readings (what the load channel listens to): one-sample spikes on one
    servo, or one servo that reads 0 A from a time on (a dead current sense; its position still works)."""

    spike_servo_id: int | None = Field(
        default=None, ge=0, le=253, description="spikes on this servo [bus ID]"
    )
    spike_rate_hz: float = Field(default=0.0, ge=0.0, le=100.0, description="mean rate of spikes [Hz]")
    spike_a: float = Field(default=0.0, ge=0.0, le=5.0, description="spike size, random sign [A]")
    zero_servo_id: int | None = Field(default=None, ge=0, le=253, description="this servo reads 0 A [bus ID]")
    zero_at_s: SimTime = 0.0


class GyroFaults(Strict):
    spike_rate_hz: float = Field(
        default=0.0, ge=0.0, le=100.0, description="mean rate of one-sample spikes [Hz]"
    )
    spike_rad_s: float = Field(
        default=0.0, ge=0.0, le=35.0, description="spike size, random axis and sign [rad/s]"
    )
    bias_jump_at_s: SimTime | None = Field(default=None, description="a bias step at this time")
    bias_jump_rad_s: tuple[RadPerS, RadPerS, RadPerS] = (0.0, 0.0, 0.0)
    silent_from_s: SimTime | None = Field(
        default=None,
        description="the companion's gyro stream (HIGHRES_IMU) stops at this time; the autopilot flies on",
    )


class Gust(Strict):
    """A force on the body's centre of mass, world NED, for `duration_s` (a wind gust)."""

    at_s: SimTime
    force_ned_n: tuple[Newton, Newton, Newton]
    duration_s: float = Field(gt=0.0, le=30.0, description="[s]")


class FalseContact(Strict):
    """A body torque impulse (a bump, a bird, a cable) that the observer cannot tell from a contact."""

    at_s: SimTime | None = Field(default=None, description="absolute time")
    after_first_contact_s: float | None = Field(
        default=None, ge=0.0, le=600.0, description="this long after the first true roof contact [s]"
    )
    torque_body_nm: tuple[NewtonMeter, NewtonMeter, NewtonMeter] = (1.0, 0.0, 0.0)
    duration_s: float = Field(default=0.15, gt=0.0, le=5.0, description="[s]")

    @model_validator(mode="after")
    def _when(self) -> Self:
        if (self.at_s is None) == (self.after_first_contact_s is None):
            raise ValueError("give exactly one of at_s, after_first_contact_s")
        return self


class RoofFaults(Strict):
    """The roof is not where the mission expects it (the probing start stays at the nominal place)."""

    missing: bool = Field(default=False, description="no roof at all")
    offset_ned_m: Vec3 = Field(default=(0.0, 0.0, 0.0), description="true roof = configured + this [m]")


class BatteryFaults(Strict):
    """A draining battery: remaining = 1 - drain (t - start), voltage linear in remaining."""

    drain_start_s: SimTime | None = Field(default=None, description="None: always full")
    drain_per_s: float = Field(
        default=0.0, ge=0.0, le=1.0, description="fraction of capacity per second [1/s]"
    )
    full_v: float = Field(default=25.2, gt=0.0, le=60.0, description="6S full [V]")
    empty_v: float = Field(default=19.8, gt=0.0, le=60.0, description="6S empty [V]")


class FaultsConfig(Strict):
    servo_bus: ServoBusFaults = ServoBusFaults()
    current: CurrentFaults = CurrentFaults()
    gyro: GyroFaults = GyroFaults()
    gusts: tuple[Gust, ...] = Field(default=(), max_length=20)
    false_contact: FalseContact | None = None
    roof: RoofFaults = RoofFaults()
    battery: BatteryFaults = BatteryFaults()

    @property
    def any(self) -> bool:
        return self != FaultsConfig()


class Scenario(Strict):
    name: str = Field(default="default", min_length=1, max_length=64)
    description: str = Field(default="", max_length=500)
    roof: RoofConfig = RoofConfig()
    start: StartConfig = StartConfig()
    noise: NoiseConfig = NoiseConfig()
    mismatch: MismatchConfig = MismatchConfig()
    probe_start_ned_m: Vec3 | None = Field(
        default=None, description="override of the mission's probing start [m]"
    )
    physics_hz: int = Field(default=1000, ge=240, le=4000, description="physics step rate [Hz]")
    gyro_rate_hz: float = Field(default=250.0, gt=0.0, le=2000.0, description="published gyro rate [Hz]")
    motor_rate_hz: float = Field(
        default=250.0, gt=0.0, le=2000.0, description="published motor-command rate [Hz]"
    )
    arms_rate_hz: float = Field(default=100.0, gt=0.0, le=1000.0, description="servo bus cycle rate [Hz]")
    solver_iterations: int = Field(default=50, ge=5, le=500, description="PyBullet solver iterations [-]")
    max_sim_time_s: float = Field(default=600.0, gt=0.0, le=36000.0, description="the run ends here [s]")
    seed: int = Field(default=0, ge=0, le=2**32 - 1, description="noise seed [-]")
    faults: FaultsConfig = Field(default=FaultsConfig(), description="injected faults (none by default)")
    hardware: HardwareConfig = Field(
        default=HardwareConfig(),
        description="the real vehicle's error sources (off by default; sim/hardware.py)",
    )

    @model_validator(mode="after")
    def _rates(self) -> Self:
        for name in ("gyro_rate_hz", "motor_rate_hz", "arms_rate_hz"):
            if getattr(self, name) > self.physics_hz:
                raise ValueError(f"{name} must not exceed physics_hz")
        return self

    @classmethod
    def from_slope(cls, incline_deg: float, heading_deg: float = 90.0, **kw: object) -> Scenario:
        """The default scenario with a roof of this incline and downhill heading (CLI `--slope`)."""
        roof = RoofConfig(incline_deg=incline_deg, heading_deg=heading_deg)
        return cls.model_validate({"name": f"slope-{incline_deg:g}", "roof": roof, **kw})


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario YAML; a bare name ('paper-20.6') is looked up in sim/scenarios/."""
    p = Path(path)
    if not p.exists() and p.parent == Path() and (SCENARIO_DIR / f"{p.name}.yaml").exists():
        p = SCENARIO_DIR / f"{p.name}.yaml"
    return load_model(p, Scenario)
