"""The preflight checklist's items from measured values (pure: no I/O; `gather` measures).

Each item passes or fails with the value measured, what passes, and what to do when it fails. The rules
are deploy/PX4.md's (the parameters the mission relies on) and the vehicle config's (servo IDs, models,
joint limits, the stowed pose, the pivot separation).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from typing import Literal

from uamflight.config.vehicle import ARM_SIDES, JointLimit, VehicleConfig
from uamflight.model.arm import pivots_separated

Group = Literal["autopilot", "servos", "system"]
RATE_SHARE = 0.9  # a stream at 90 % of the asked rate passes (PX4 schedules on its own tick)
STOWED_TOLERANCE_DEG = 10.0  # a joint this far from its stowed angle is not "near the stowed pose"
TEMPERATURE_MARGIN_C = 10.0  # this far below the servo's own Max_Temperature_Limit
ATTITUDE_RATE_HZ = 50.0  # what the backend asks for (uamflight.backends.mavsdk Rates.attitude_hz)
MIN_FREE_DISK_MB = 200.0  # a whole mission's flight log is ~9 MB (SITL, measured): room for ~20
EARLIEST_CLOCK_UNIX_S = 1735689600.0  # 2025-01-01: an RTC-less board that booted without NTP is in 1970


@dataclass(frozen=True)
class Item:
    group: Group
    name: str
    ok: bool
    value: str
    expect: str
    fix: str = ""

    def as_dict(self) -> dict[str, object]:
        return {**asdict(self), "fix": "" if self.ok else self.fix}


def _bits(v: float, mask: int) -> bool:
    return (int(v) & mask) == mask


# name -> (PX4 types it INT32, what passes, what to do); the rule itself is _param_ok's (deploy/PX4.md).
PARAM_RULES: dict[str, tuple[bool, str, str]] = {
    "COM_OF_LOSS_T": (False, "0 < T <= 1.0 s (0.5: deploy/PX4.md)", "param set COM_OF_LOSS_T 0.5"),
    "COM_OBL_RC_ACT": (True, "4 (Land) or 5 (Hold)", "param set COM_OBL_RC_ACT 5"),
    "COM_RCL_EXCEPT": (True, "bit 2 set (RC loss does not end offboard)", "param set COM_RCL_EXCEPT 4"),
    "EKF2_EV_CTRL": (
        True,
        "bits 0, 1, 3 (vision horizontal and vertical position, yaw): 11 or 15",
        "param set EKF2_EV_CTRL 15",
    ),
    "IMU_INTEG_RATE": (True, ">= flight.imu_rate_hz", "param set IMU_INTEG_RATE 250 (or more), reboot"),
}


def _param_ok(name: str, v: float, imu_rate_hz: float) -> bool:
    if name == "COM_OF_LOSS_T":
        return 0.0 < v <= 1.0
    if name == "COM_OBL_RC_ACT":
        return round(v) in (4, 5)
    if name == "COM_RCL_EXCEPT":
        return _bits(v, 0b100)
    if name == "EKF2_EV_CTRL":
        return _bits(v, 0b1011)
    if name == "IMU_INTEG_RATE":
        return v >= imu_rate_hz
    raise KeyError(name)


@dataclass
class AutopilotReadings:
    url: str
    connected: bool
    error: str = ""  # why not connected, or what the link refused
    firmware: str | None = None
    params: Mapping[str, float | None] = field(default_factory=dict)
    rates_hz: Mapping[str, float] = field(default_factory=dict)  # imu, motors, attitude
    position_ok: bool = False
    armed: bool = False
    landed: bool = True


def autopilot_items(r: AutopilotReadings, imu_rate_hz: float, motor_rate_hz: float) -> list[Item]:
    g: Group = "autopilot"
    if not r.connected:
        return [
            Item(
                g,
                "heartbeat",
                False,
                r.error or "no autopilot",
                f"an autopilot on {r.url}",
                "check the cable/URL (flight.url), PX4 running, MAV_1_CONFIG (deploy/PX4.md)",
            )
        ]
    out = [
        Item(g, "heartbeat", True, f"autopilot on {r.url}", f"an autopilot on {r.url}"),
        Item(
            g,
            "firmware",
            r.firmware is not None,
            r.firmware or "not reported",
            "a PX4 version",
            "update PX4 (AUTOPILOT_VERSION unanswered)",
        ),
    ]
    for name, (_, expect, fix) in PARAM_RULES.items():
        v = r.params.get(name)
        ok = v is not None and _param_ok(name, v, imu_rate_hz)
        shown = "not readable" if v is None else f"{v:g}"
        if name == "IMU_INTEG_RATE":
            expect = f">= {imu_rate_hz:g} Hz (flight.imu_rate_hz)"
        out.append(Item(g, f"param {name}", ok, shown, expect, fix))
    for stream, asked, fix in (
        ("imu", imu_rate_hz, "IMU_INTEG_RATE, MAV_1_RATE, the link's baud (deploy/PX4.md)"),
        ("motors", motor_rate_hz, "MAV_1_RATE and the link's baud (ACTUATOR_OUTPUT_STATUS)"),
        ("attitude", ATTITUDE_RATE_HZ, "MAV_1_RATE and the link's baud (ATTITUDE_QUATERNION)"),
    ):
        hz = r.rates_hz.get(stream, 0.0)
        out.append(
            Item(
                g,
                f"rate {stream}",
                hz >= RATE_SHARE * asked,
                f"{hz:.0f} Hz",
                f">= {RATE_SHARE * asked:.0f} Hz ({asked:g} asked)",
                fix,
            )
        )
    out.append(
        Item(
            g,
            "position estimate",
            r.position_ok,
            "valid" if r.position_ok else "not valid",
            "local position and home valid",
            "mocap running and fused: EKF2_EV_CTRL, EKF2_HGT_REF",
        )
    )
    on_ground = r.landed and not r.armed
    out.append(
        Item(
            g,
            "on the ground, disarmed",
            on_ground,
            f"{'landed' if r.landed else 'in the air'}, {'armed' if r.armed else 'disarmed'}",
            "landed and disarmed",
            "land and disarm before a flight",
        )
    )
    return out


@dataclass
class ServoReading:
    servo_id: int
    answered: bool
    model: int | None = None
    voltage_v: float | None = None
    voltage_range_v: tuple[float, float] | None = None  # the servo's own Min/Max_Voltage_Limit
    temperature_c: float | None = None
    max_temperature_c: float | None = None
    torque_toggles: bool | None = None  # Torque_Enable written 1 and 0, each read back
    q_rad: float | None = None  # the joint angle its position gives (the driver's mapping)


@dataclass
class BusReadings:
    port: str
    opened: bool
    error: str = ""
    servos: Mapping[int, ServoReading] = field(default_factory=dict)


def servo_items(r: BusReadings, vehicle: VehicleConfig, models: Mapping[str, int]) -> list[Item]:
    g: Group = "servos"
    if not r.opened:
        return [
            Item(
                g,
                "bus",
                False,
                r.error,
                f"the servo bus on {r.port}",
                "check arms.port, the adapter's cable and power (uamflight servo scan)",
            )
        ]
    out = [Item(g, "bus", True, f"open on {r.port}", f"the servo bus on {r.port}")]
    q_now: dict[str, list[float | None]] = {}
    for side in ARM_SIDES:
        arm = vehicle.arms[side]
        limits = (arm.q1, arm.q2, arm.q3)
        q_now[side] = []
        for j, servo in enumerate(arm.servos):
            s = r.servos.get(servo.id, ServoReading(servo.id, False))
            label = f"{side} q{j + 1} (ID {servo.id})"
            want_model = models.get(servo.model)
            if not s.answered:
                out.append(
                    Item(
                        g,
                        label,
                        False,
                        "no reply",
                        f"answers as {servo.model}",
                        "check its cable, ID and baud (uamflight servo scan)",
                    )
                )
                q_now[side].append(None)
                continue
            problems, fixes = _servo_problems(s, servo.model, want_model, limits[j], arm.stowed_q_rad[j])
            q_now[side].append(s.q_rad)
            value = (
                ", ".join(problems)
                if problems
                else (
                    f"{servo.model}, {s.voltage_v or 0:.1f} V, {s.temperature_c or 0:.0f} degC, "
                    f"q {math.degrees(s.q_rad or 0.0):.1f} deg"
                )
            )
            out.append(
                Item(
                    g,
                    label,
                    not problems,
                    value,
                    f"{servo.model}, supply and temperature in range, torque toggles, "
                    f"within limits, within {STOWED_TOLERANCE_DEG:g} deg of stowed",
                    "; ".join(dict.fromkeys(fixes)),
                )
            )
    q1r, q1l = q_now["right"][0], q_now["left"][0]
    if q1r is not None and q1l is not None:
        ok = pivots_separated(q1r, q1l, vehicle.pivot_separation_min_rad)
        out.append(
            Item(
                g,
                "pivot separation",
                ok,
                f"q1 right {math.degrees(q1r):.1f}, left {math.degrees(q1l):.1f} deg",
                f">= {math.degrees(vehicle.pivot_separation_min_rad):.0f}"
                " deg apart (vehicle.pivot_separation_min_rad)",
                "fold the arms apart",
            )
        )
    return out


def _servo_problems(
    s: ServoReading, model: str, want_model: int | None, lim: JointLimit, stow_rad: float
) -> tuple[list[str], list[str]]:
    """What is wrong with one answering servo, and what to do about each."""
    problems: list[str] = []
    fixes: list[str] = []
    if want_model is not None and s.model != want_model:
        problems.append(f"model {s.model} (not {model} {want_model})")
        fixes.append("the vehicle config's model, or the servo")
    if s.voltage_v is not None and s.voltage_range_v is not None:
        lo, hi = s.voltage_range_v
        if not lo <= s.voltage_v <= hi:
            problems.append(f"{s.voltage_v:.1f} V outside {lo:.1f}-{hi:.1f} V")
            fixes.append("the servo supply")
    t_c, t_max_c = s.temperature_c, s.max_temperature_c
    if t_c is not None and t_max_c is not None and t_c > t_max_c - TEMPERATURE_MARGIN_C:
        problems.append(f"{t_c:.0f} degC (limit {t_max_c:.0f})")
        fixes.append("let it cool")
    if s.torque_toggles is False:
        problems.append("Torque_Enable does not read back")
        fixes.append("check the servo's Lock and errors")
    if s.q_rad is None:
        problems.append("no position")
        return problems, fixes
    if not lim.min_rad <= s.q_rad <= lim.max_rad:
        problems.append(f"q {math.degrees(s.q_rad):.1f} deg outside its limits")
        fixes.append("the servo's Homing_Offset (uamflight servo calibrate)")
    if abs(s.q_rad - stow_rad) > math.radians(STOWED_TOLERANCE_DEG):
        problems.append(f"{math.degrees(s.q_rad - stow_rad):+.1f} deg from stowed")
        fixes.append("fold the arm to its stowed pose")
    return problems, fixes


@dataclass
class SystemReadings:
    zenoh: Sequence[tuple[str, str]] = ()  # (endpoint, "" when listening or the error)
    log_dir: str | None = None
    free_mb: float | None = None
    log_dir_error: str = ""
    wall_clock_unix_s: float = 0.0


def system_items(r: SystemReadings, telemetry_enabled: bool) -> list[Item]:
    g: Group = "system"
    out: list[Item] = []
    if telemetry_enabled:
        for endpoint, err in r.zenoh:
            out.append(
                Item(
                    g,
                    f"zenoh {endpoint}",
                    not err,
                    err or "listening",
                    "a Zenoh listener",
                    "a free port and a local address in telemetry.listen",
                )
            )
    if r.log_dir is not None:
        ok = not r.log_dir_error and r.free_mb is not None and r.free_mb >= MIN_FREE_DISK_MB
        shown = r.log_dir_error or f"{r.free_mb:.0f} MB free for {r.log_dir}"
        out.append(
            Item(
                g,
                "log disk",
                ok,
                shown,
                f">= {MIN_FREE_DISK_MB:.0f} MB free, writable",
                "free space or another log_dir",
            )
        )
    ok = r.wall_clock_unix_s >= EARLIEST_CLOCK_UNIX_S
    out.append(
        Item(
            g,
            "clock",
            ok,
            datetime.fromtimestamp(r.wall_clock_unix_s, UTC).strftime("%Y-%m-%d %H:%M:%S UTC"),
            "after 2025-01-01",
            "set the clock (NTP, or `date -s`): flight logs are named and stamped by it",
        )
    )
    return out
