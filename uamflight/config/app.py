"""Application config (config/sitl.yaml, config/flight.yaml): which backends fly the mission."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from uamflight.config.base import Strict


class SimFlightBackend(Strict):
    """The in-process PyBullet world, lockstep on sim time."""

    type: Literal["sim"] = "sim"


class MavsdkFlightBackend(Strict):
    """PX4 over MAVSDK 4.x."""

    type: Literal["mavsdk"] = "mavsdk"
    url: str = Field(default="udpin://0.0.0.0:14540", min_length=6, max_length=256, description="MAVSDK URL")
    connect_timeout_s: float = Field(default=10.0, gt=0.0, le=300.0)
    command_timeout_s: float = Field(default=5.0, gt=0.0, le=60.0)
    setpoint_rate_hz: float = Field(default=20.0, ge=2.5, le=200.0, description="offboard stream rate [Hz]")
    imu_rate_hz: float = Field(default=250.0, gt=0.0, le=2000.0, description="HIGHRES_IMU rate [Hz]")
    motor_rate_hz: float = Field(default=100.0, gt=0.0, le=1000.0, description="motor output rate [Hz]")


class SimArmsBackend(Strict):
    type: Literal["sim"] = "sim"


class FeetechArmsBackend(Strict):
    """Six Feetech STS servos on one half-duplex bus."""

    type: Literal["feetech"] = "feetech"
    port: str = Field(default="/dev/uamflight-servos", min_length=1, max_length=256)
    baud: int = Field(default=1_000_000, ge=9600, le=3_000_000, description="bus baud rate [bit/s]")
    retries: int = Field(default=2, ge=0, le=10, description="bus-level retries per transaction")
    cycle_hz: float = Field(default=100.0, gt=0.0, le=1000.0, description="full-state read rate [Hz]")
    on_servo_lost: Literal["hold", "torque_off"] = Field(default="hold", description="safe state")


FlightBackend = Annotated[SimFlightBackend | MavsdkFlightBackend, Field(discriminator="type")]
ArmsBackend = Annotated[SimArmsBackend | FeetechArmsBackend, Field(discriminator="type")]


class TelemetryConfig(Strict):
    enabled: bool = False
    listen: tuple[str, ...] = Field(default=("tcp/127.0.0.1:7447",), max_length=8)
    connect: tuple[str, ...] = Field(default=(), max_length=8)


class AppConfig(Strict):
    vehicle_id: str = Field(default="sim", pattern=r"^[A-Za-z0-9_-]{1,32}$", description="Zenoh key chunk")
    vehicle_file: str = Field(default="vehicle.yaml", min_length=1, description="relative to this file")
    mission_file: str = Field(default="mission.yaml", min_length=1, description="relative to this file")
    flight: FlightBackend = SimFlightBackend()
    arms: ArmsBackend = SimArmsBackend()
    telemetry: TelemetryConfig = TelemetryConfig()
    log_dir: str | None = Field(default=None, description="flight logs go here when set")
