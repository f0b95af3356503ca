"""The preflight checklist's rules (uamflight.preflight.checks) on measured values, no devices."""

from __future__ import annotations

import dataclasses
import math

import pytest

from uamflight.backends.feetech.registers import MODEL_NUMBERS
from uamflight.config import VehicleConfig
from uamflight.config.vehicle import ARM_SIDES
from uamflight.preflight.checks import (
    EARLIEST_CLOCK_UNIX_S,
    MIN_FREE_DISK_MB,
    AutopilotReadings,
    BusReadings,
    ServoReading,
    SystemReadings,
    autopilot_items,
    servo_items,
    system_items,
)

GOOD_PARAMS = {
    "COM_OF_LOSS_T": 0.5,
    "COM_OBL_RC_ACT": 5.0,
    "COM_RCL_EXCEPT": 4.0,
    "EKF2_EV_CTRL": 15.0,
    "IMU_INTEG_RATE": 250.0,
}
GOOD_RATES = {"imu": 249.0, "motors": 100.0, "attitude": 50.0}


def _ap(**changes: object) -> AutopilotReadings:
    base = AutopilotReadings(
        "udpin://x:1", True, firmware="1.15.0", params=GOOD_PARAMS, rates_hz=GOOD_RATES, position_ok=True
    )
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]


def _failed(items: list) -> set[str]:  # type: ignore[type-arg]
    return {i.name for i in items if not i.ok}


def test_a_ready_autopilot_passes_every_item() -> None:
    items = autopilot_items(_ap(), 250.0, 100.0)
    assert _failed(items) == set() and len(items) == 12


@pytest.mark.parametrize(
    ("name", "bad", "good"),
    [
        ("COM_OF_LOSS_T", 1.5, 1.0),
        ("COM_OF_LOSS_T", 0.0, 0.2),
        ("COM_OBL_RC_ACT", 0.0, 4.0),  # 0: Position mode (needs RC), 4 Land, 5 Hold
        ("COM_RCL_EXCEPT", 3.0, 7.0),  # bit 2: offboard
        ("EKF2_EV_CTRL", 7.0, 11.0),  # bits 0, 1, 3: position and yaw (velocity optional)
        ("IMU_INTEG_RATE", 200.0, 400.0),
    ],
)
def test_each_parameter_rule(name: str, bad: float, good: float) -> None:
    for value, ok in ((bad, False), (good, True), (None, False)):
        items = autopilot_items(_ap(params={**GOOD_PARAMS, name: value}), 250.0, 100.0)
        assert (f"param {name}" not in _failed(items)) is ok, (name, value)


def test_rates_pass_at_90_percent_of_what_the_config_asks() -> None:
    assert _failed(autopilot_items(_ap(rates_hz={**GOOD_RATES, "imu": 226.0}), 250.0, 100.0)) == set()
    items = autopilot_items(_ap(rates_hz={**GOOD_RATES, "imu": 224.0, "attitude": 10.0}), 250.0, 100.0)
    assert _failed(items) == {"rate imu", "rate attitude"}


def test_no_autopilot_is_one_failed_item_that_says_why() -> None:
    (item,) = autopilot_items(AutopilotReadings("udpin://x:1", False, "not ready in 10 s"), 250.0, 100.0)
    assert not item.ok and item.value == "not ready in 10 s" and "flight.url" in item.fix


def test_in_the_air_or_armed_fails() -> None:
    assert "on the ground, disarmed" in _failed(autopilot_items(_ap(armed=True), 250.0, 100.0))
    assert "on the ground, disarmed" in _failed(autopilot_items(_ap(landed=False), 250.0, 100.0))


def _bus(vehicle: VehicleConfig, **per_id: dict[str, object]) -> BusReadings:
    servos = {}
    for side in ARM_SIDES:
        arm = vehicle.arms[side]
        for j, s in enumerate(arm.servos):
            r = ServoReading(
                s.id, True, MODEL_NUMBERS[s.model], 12.0, (4.0, 14.0), 30.0, 70.0, True, arm.stowed_q_rad[j]
            )
            servos[s.id] = dataclasses.replace(r, **per_id.get(str(s.id), {}))  # type: ignore[arg-type]
    return BusReadings("/dev/x", True, servos=servos)


def test_stowed_servos_in_range_pass(vehicle: VehicleConfig) -> None:
    items = servo_items(_bus(vehicle), vehicle, MODEL_NUMBERS)
    assert _failed(items) == set() and len(items) == 8  # the bus, six servos, the pivot separation


def test_each_servo_problem_fails_that_servo_with_what_to_do(vehicle: VehicleConfig) -> None:
    sid = vehicle.arms["right"].servos[0].id
    stow = vehicle.arms["right"].stowed_q_rad[0]
    cases = {
        "answered": (False, "no reply"),
        "model": (1, "model 1"),
        "voltage_v": (3.5, "outside"),
        "temperature_c": (65.0, "degC (limit 70)"),
        "torque_toggles": (False, "Torque_Enable"),
        "q_rad": (stow + math.radians(20.0), "from stowed"),
    }
    for field, (value, says) in cases.items():
        items = servo_items(_bus(vehicle, **{str(sid): {field: value}}), vehicle, MODEL_NUMBERS)
        bad = [i for i in items if not i.ok]
        assert [i.name for i in bad] == [f"right q1 (ID {sid})"], (field, bad)
        assert says in bad[0].value and bad[0].fix, (field, bad[0])


def test_a_joint_outside_its_limits_says_calibrate(vehicle: VehicleConfig) -> None:
    arm = vehicle.arms["left"]
    sid = arm.servos[1].id
    items = servo_items(_bus(vehicle, **{str(sid): {"q_rad": arm.q2.max_rad + 0.1}}), vehicle, MODEL_NUMBERS)
    (bad,) = [i for i in items if not i.ok]
    assert "outside its limits" in bad.value and "servo calibrate" in bad.fix


def test_an_unopened_bus_is_one_item(vehicle: VehicleConfig) -> None:
    (item,) = servo_items(BusReadings("/dev/x", False, "cannot open"), vehicle, MODEL_NUMBERS)
    assert not item.ok and item.value == "cannot open" and "arms.port" in item.fix


def test_system_items() -> None:
    ok = SystemReadings([("tcp/127.0.0.1:7447", "")], "logs", MIN_FREE_DISK_MB + 1, "", EARLIEST_CLOCK_UNIX_S)
    assert _failed(system_items(ok, True)) == set()
    bad = SystemReadings([("tcp/1.2.3.4:1", "ZError: cannot bind")], "logs", 5.0, "", 0.0)
    assert _failed(system_items(bad, True)) == {"zenoh tcp/1.2.3.4:1", "log disk", "clock"}
    assert "zenoh tcp/1.2.3.4:1" not in {i.name for i in system_items(bad, False)}  # telemetry off
    assert "log disk" not in {i.name for i in system_items(SystemReadings(log_dir=None), False)}
