"""Application config (config/sitl.yaml, config/flight.yaml): which backends fly the mission."""

from __future__ import annotations

import re
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from uamflight.config.base import Strict
from uamflight.config.mission import ApproachConfig
from uamflight.config.px4_streams import UNUSED_ONBOARD_STREAMS


class SimFlightConfig(Strict):
    """The in-process PyBullet world, lockstep on sim time."""

    type: Literal["sim"] = "sim"


def udpin_address(url: str) -> tuple[str, int] | None:
    """(host, port) of a MAVSDK `udpin://HOST:PORT` url; None for any other kind."""
    m = re.fullmatch(r"udpin://([^:/]+):(\d{1,5})", url)
    if m is None or not 0 < int(m.group(2)) < 65536:
        return None
    return m.group(1), int(m.group(2))


def serial_address(url: str) -> tuple[str, int] | None:
    """(device, baud) of a MAVSDK `serial://DEVICE:BAUD` url (`serial:///dev/ttyAMA0:921600`); None for any
    other kind."""
    m = re.fullmatch(r"serial://(/[^:]+):(\d{3,8})", url)
    if m is None:
        return None
    return m.group(1), int(m.group(2))


class MavsdkFlightConfig(Strict):
    """PX4 over MAVSDK 4.x."""

    type: Literal["mavsdk"] = "mavsdk"
    url: str = Field(default="udpin://0.0.0.0:14540", min_length=6, max_length=256, description="MAVSDK URL")
    connect_timeout_s: float = Field(default=10.0, gt=0.0, le=300.0)
    command_timeout_s: float = Field(default=5.0, gt=0.0, le=60.0)
    command_retries: int = Field(
        default=2, ge=0, le=10, description="times a command the autopilot did not answer is sent again"
    )
    setpoint_rate_hz: float = Field(default=20.0, ge=2.5, le=200.0, description="offboard stream rate [Hz]")
    imu_rate_hz: float = Field(default=250.0, gt=0.0, le=2000.0, description="HIGHRES_IMU rate [Hz]")
    motor_rate_hz: float = Field(default=100.0, gt=0.0, le=1000.0, description="motor output rate [Hz]")
    sample_path: Literal["auto", "direct", "mavsdk"] = Field(
        default="auto",
        description="how HIGHRES_IMU and ACTUATOR_OUTPUT_STATUS reach the observer: `direct`, decoded by the"
        " app, which owns the link and forwards the rest to MAVSDK (a udpin:// url: backends/mavsdk/"
        "splitter.py, 0.66-0.82x the app's CPU, docs/cost.md; a serial:// url: serial_link.py, frames"
        " checked by their CRC); `mavsdk`, through MAVSDK's callbacks (any url); `auto`, direct on a"
        " udpin:// or serial:// url, else mavsdk",
    )
    stop_streams: tuple[str, ...] = Field(
        default=tuple(UNUSED_ONBOARD_STREAMS),
        max_length=len(UNUSED_ONBOARD_STREAMS),
        description="PX4 streams nobody reads, stopped on our link at start (uamflight.config.px4_streams);"
        " () keeps PX4's onboard defaults",
    )

    @property
    def direct_samples(self) -> bool:
        """Whether the app decodes the samples itself (sample_path direct, or auto on a udpin url)."""
        ownable = udpin_address(self.url) is not None or serial_address(self.url) is not None
        return self.sample_path == "direct" or (self.sample_path == "auto" and ownable)

    @model_validator(mode="after")
    def _direct_needs_an_ownable_link(self) -> MavsdkFlightConfig:
        if (
            self.sample_path == "direct"
            and udpin_address(self.url) is None
            and serial_address(self.url) is None
        ):
            raise ValueError(
                f"sample_path direct needs a udpin://HOST:PORT or serial://DEVICE:BAUD url (got"
                f" {self.url!r}); for a TCP link set sample_path: mavsdk"
            )
        return self

    @field_validator("stop_streams")
    @classmethod
    def _known_streams(cls, names: tuple[str, ...]) -> tuple[str, ...]:
        unknown = [n for n in names if n not in UNUSED_ONBOARD_STREAMS]
        if unknown:
            raise ValueError(
                f"not a stream uamflight may stop: {', '.join(unknown)}"
                f" (known: {', '.join(UNUSED_ONBOARD_STREAMS)})"
            )
        return names


class SimArmsConfig(Strict):
    type: Literal["sim"] = "sim"


class FeetechArmsConfig(Strict):
    """Six Feetech STS servos on one half-duplex bus."""

    type: Literal["feetech"] = "feetech"
    port: str = Field(default="/dev/uamflight-servos", min_length=1, max_length=256)
    baud: int = Field(default=1_000_000, ge=9600, le=3_000_000, description="bus baud rate [bit/s]")
    retries: int = Field(default=2, ge=0, le=10, description="bus-level retries per transaction")
    cycle_hz: float = Field(default=100.0, gt=0.0, le=1000.0, description="full-state read rate [Hz]")
    on_servo_lost: Literal["hold", "torque_off"] = Field(default="hold", description="safe state")
    bus_margin_s: float = Field(
        default=0.004,  # = uamflight.backends.feetech.bus.DEFAULT_MARGIN_S (a test keeps them equal)
        gt=0.0,
        le=1.0,
        description="per-transaction slack beyond the wire time [s]: USB turnaround (~1 ms on CH343/CP2102,"
        " FTDI at latency_timer 1) plus scheduling; 4 ms suits a real adapter. The wire SITL's servos are a"
        " thread in a busy child process on a loaded machine, late by 30-100 ms now and then: it uses 0.25 s",
    )


FlightBackend = Annotated[SimFlightConfig | MavsdkFlightConfig, Field(discriminator="type")]
ArmsBackend = Annotated[SimArmsConfig | FeetechArmsConfig, Field(discriminator="type")]


class TelemetryRates(Strict):
    """Per-topic publish rate limits [Hz] on the message's own t_s; events (contact, surface, landing,
    log) are never rate-limited."""

    observer: float = Field(default=100.0, gt=0.0, le=2000.0)
    state: float = Field(default=20.0, gt=0.0, le=1000.0)
    arms: float = Field(default=20.0, gt=0.0, le=1000.0)
    health: float = Field(default=2.0, gt=0.0, le=100.0)


class TelemetryConfig(Strict):
    enabled: bool = False
    listen: tuple[str, ...] = Field(default=("tcp/127.0.0.1:7447",), max_length=8)
    connect: tuple[str, ...] = Field(default=(), max_length=8)
    # Off: the vehicle only talks to the configured endpoints (deterministic, no LAN discovery).
    multicast_scouting: bool = False
    connect_timeout_s: float = Field(default=2.0, gt=0.0, le=60.0, description="wait for connect peers [s]")
    rates_hz: TelemetryRates = TelemetryRates()
    queue_depth: int = Field(default=256, ge=4, le=65536, description="hand-off depth per topic [messages]")
    # Zenoh transport auth (transport.auth.usrpwd): peers connecting to our listeners must appear in
    # this `user:password` file; `user` / `password_file` are what we present when we connect out.
    usrpwd_dictionary_file: str | None = Field(default=None, max_length=4096)
    user: str | None = Field(default=None, pattern=r"^[A-Za-z0-9_.-]{1,64}$")
    password_file: str | None = Field(default=None, max_length=4096)
    # Application-level command auth: `ground_station_id:token` lines; no file = every command refused.
    ground_stations_file: str | None = Field(default=None, max_length=4096)
    command_timeout_s: float = Field(default=1.0, gt=0.0, le=30.0, description="handler reply deadline [s]")


class AppConfig(Strict):
    vehicle_id: str = Field(default="sim", pattern=r"^[A-Za-z0-9_-]{1,32}$", description="Zenoh key chunk")
    vehicle_file: str = Field(default="vehicle.yaml", min_length=1, description="relative to this file")
    mission_file: str = Field(default="mission.yaml", min_length=1, description="relative to this file")
    flight: FlightBackend = SimFlightConfig()
    arms: ArmsBackend = SimArmsConfig()
    telemetry: TelemetryConfig = TelemetryConfig()
    event_loop: Literal["asyncio", "uvloop"] = Field(
        default="asyncio",
        description="the app's event loop: asyncio's own, or uvloop (libuv; the extra uamflight[uvloop]): "
        "0.90-0.94x the CPU of a bare mission in docs/cost.md, its timers to the millisecond",
    )
    log_dir: str | None = Field(default=None, description="flight logs go here when set")
    log_rotate_mb: float | None = Field(
        default=256.0,
        ge=1.0,
        le=65536.0,
        description="a flight log goes on in a new part file (flight.1.mcap, ...) past this size [MB]; "
        "null: one file however long the flight (a mission's log is ~20 MB; an hour of hovering ~300 MB)",
    )
    # Where this vehicle's roof is: the site, not the method. Set, it replaces mission_file's `approach`
    # (one mission file for the lab and the wire SITL, whose roof is elsewhere: config/sitl-wire.yaml).
    approach: ApproachConfig | None = Field(
        default=None, description="the probing start and heading of this site, over mission_file's"
    )
