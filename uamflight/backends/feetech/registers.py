"""The STS/SMS control table as data (shared notes/feetech-protocol.md section 3, [WIKI-STS], [LR tables.py]).

STS servos are little-endian (low byte at the lower address). Signed registers use sign-magnitude with a
per-register sign bit, not two's complement; `sign_bit` is None for unsigned registers. Addresses below 40
live in EEPROM (persist only when Lock = 0), 40 and above in SRAM (lost at power-off).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Access = Literal["R", "RW"]
Area = Literal["EEPROM", "SRAM"]

EEPROM_END_ADDRESS = 40  # first SRAM address

STEPS_PER_REV = 4096  # STS/SMS magnetic encoder resolution
CENTER_STEPS = 2048  # the mid position; our zero of the servo angle
CURRENT_A_PER_COUNT = 0.0065  # Present_Current: 6.5 mA per count
VOLTAGE_V_PER_COUNT = 0.1
LOAD_FRACTION_PER_COUNT = 0.001  # Present_Load is PWM duty in 0.1 %


@dataclass(frozen=True, slots=True)
class Register:
    name: str
    address: int
    size: int
    sign_bit: int | None = None
    unit: str = ""
    access: Access = "RW"

    @property
    def area(self) -> Area:
        return "EEPROM" if self.address < EEPROM_END_ADDRESS else "SRAM"

    @property
    def max_raw(self) -> int:
        return (1 << (8 * self.size)) - 1


FIRMWARE_MAJOR = Register("Firmware_Major", 0, 1, access="R")
FIRMWARE_MINOR = Register("Firmware_Minor", 1, 1, access="R")
MODEL_NUMBER = Register("Model_Number", 3, 2, access="R")
ID = Register("ID", 5, 1)
BAUD_RATE = Register("Baud_Rate", 6, 1, unit="code")
RETURN_DELAY = Register("Return_Delay", 7, 1, unit="2 us")
RESPONSE_STATUS_LEVEL = Register("Response_Status_Level", 8, 1)
MIN_ANGLE_LIMIT = Register("Min_Angle_Limit", 9, 2, unit="step")
MAX_ANGLE_LIMIT = Register("Max_Angle_Limit", 11, 2, unit="step")
MAX_TEMPERATURE = Register("Max_Temperature_Limit", 13, 1, unit="degC")
MAX_VOLTAGE = Register("Max_Voltage_Limit", 14, 1, unit="0.1 V")
MIN_VOLTAGE = Register("Min_Voltage_Limit", 15, 1, unit="0.1 V")
MAX_TORQUE = Register("Max_Torque_Limit", 16, 2, unit="0.1 %")
PHASE = Register("Phase", 18, 1, unit="bits")
UNLOADING_CONDITION = Register("Unloading_Condition", 19, 1, unit="bits")
LED_ALARM_CONDITION = Register("LED_Alarm_Condition", 20, 1, unit="bits")
P_COEFFICIENT = Register("P_Coefficient", 21, 1)
D_COEFFICIENT = Register("D_Coefficient", 22, 1)
I_COEFFICIENT = Register("I_Coefficient", 23, 1)
MIN_STARTUP_FORCE = Register("Minimum_Startup_Force", 24, 1, unit="0.1 %")
CW_DEAD_ZONE = Register("CW_Dead_Zone", 26, 1, unit="step")
CCW_DEAD_ZONE = Register("CCW_Dead_Zone", 27, 1, unit="step")
PROTECTION_CURRENT = Register("Protection_Current", 28, 2, unit="6.5 mA")
HOMING_OFFSET = Register("Homing_Offset", 31, 2, sign_bit=11, unit="step")
OPERATING_MODE = Register("Operating_Mode", 33, 1)
PROTECTIVE_TORQUE = Register("Protective_Torque", 34, 1, unit="%")
PROTECTION_TIME = Register("Protection_Time", 35, 1, unit="10 ms")
OVERLOAD_TORQUE = Register("Overload_Torque", 36, 1, unit="%")
OVERCURRENT_PROTECTION_TIME = Register("Over_Current_Protection_Time", 38, 1, unit="10 ms")
TORQUE_ENABLE = Register("Torque_Enable", 40, 1)
ACCELERATION = Register("Acceleration", 41, 1, unit="100 step/s^2")
GOAL_POSITION = Register("Goal_Position", 42, 2, sign_bit=15, unit="step")
GOAL_TIME = Register("Goal_Time", 44, 2, sign_bit=10, unit="ms or 0.1 % PWM")
GOAL_SPEED = Register("Goal_Speed", 46, 2, sign_bit=15, unit="step/s")
TORQUE_LIMIT = Register("Torque_Limit", 48, 2, unit="0.1 %")
LOCK = Register("Lock", 55, 1)
PRESENT_POSITION = Register("Present_Position", 56, 2, sign_bit=15, unit="step", access="R")
PRESENT_SPEED = Register("Present_Speed", 58, 2, sign_bit=15, unit="step/s", access="R")
PRESENT_LOAD = Register("Present_Load", 60, 2, sign_bit=10, unit="0.1 %", access="R")
PRESENT_VOLTAGE = Register("Present_Voltage", 62, 1, unit="0.1 V", access="R")
PRESENT_TEMPERATURE = Register("Present_Temperature", 63, 1, unit="degC", access="R")
ASYNC_WRITE_FLAG = Register("Async_Write_Flag", 64, 1, access="R")
STATUS = Register("Status", 65, 1, unit="bits", access="R")
MOVING = Register("Moving", 66, 1, access="R")
PRESENT_CURRENT = Register("Present_Current", 69, 2, sign_bit=15, unit="6.5 mA", access="R")
MAX_ACCELERATION = Register("Maximum_Acceleration", 85, 1)

CONTROL_TABLE: dict[str, Register] = {
    r.name: r
    for r in (
        FIRMWARE_MAJOR,
        FIRMWARE_MINOR,
        MODEL_NUMBER,
        ID,
        BAUD_RATE,
        RETURN_DELAY,
        RESPONSE_STATUS_LEVEL,
        MIN_ANGLE_LIMIT,
        MAX_ANGLE_LIMIT,
        MAX_TEMPERATURE,
        MAX_VOLTAGE,
        MIN_VOLTAGE,
        MAX_TORQUE,
        PHASE,
        UNLOADING_CONDITION,
        LED_ALARM_CONDITION,
        P_COEFFICIENT,
        D_COEFFICIENT,
        I_COEFFICIENT,
        MIN_STARTUP_FORCE,
        CW_DEAD_ZONE,
        CCW_DEAD_ZONE,
        PROTECTION_CURRENT,
        HOMING_OFFSET,
        OPERATING_MODE,
        PROTECTIVE_TORQUE,
        PROTECTION_TIME,
        OVERLOAD_TORQUE,
        OVERCURRENT_PROTECTION_TIME,
        TORQUE_ENABLE,
        ACCELERATION,
        GOAL_POSITION,
        GOAL_TIME,
        GOAL_SPEED,
        TORQUE_LIMIT,
        LOCK,
        PRESENT_POSITION,
        PRESENT_SPEED,
        PRESENT_LOAD,
        PRESENT_VOLTAGE,
        PRESENT_TEMPERATURE,
        ASYNC_WRITE_FLAG,
        STATUS,
        MOVING,
        PRESENT_CURRENT,
        MAX_ACCELERATION,
    )
}
_BY_ADDRESS = {r.address: r for r in CONTROL_TABLE.values()}


def register_at(address: int) -> Register | None:
    return _BY_ADDRESS.get(address)


def lookup(name_or_address: str) -> Register:
    """A register by name (case-insensitive, '-' or '_') or by decimal address; KeyError if unknown."""
    key = name_or_address.strip()
    if key.isdigit():
        reg = _BY_ADDRESS.get(int(key))
        if reg is None:
            raise KeyError(f"no register at address {key}")
        return reg
    norm = key.replace("-", "_").lower()
    for reg in CONTROL_TABLE.values():
        if reg.name.lower() == norm:
            return reg
    raise KeyError(f"unknown register {name_or_address!r}")


# The full-state block read every cycle: Present_Position (56) .. Present_Current (69-70).
FEEDBACK_ADDRESS = PRESENT_POSITION.address
FEEDBACK_LENGTH = PRESENT_CURRENT.address + PRESENT_CURRENT.size - FEEDBACK_ADDRESS  # 15
# The goal block written every cycle: Goal_Position, Goal_Time, Goal_Speed (42-47).
GOAL_ADDRESS = GOAL_POSITION.address
GOAL_LENGTH = GOAL_SPEED.address + GOAL_SPEED.size - GOAL_ADDRESS  # 6

# Model numbers (address 3, two bytes little-endian). Unknown numbers are reported, never rejected.
MODEL_NAMES: dict[int, str] = {
    777: "STS3215",
    2825: "STS3250",
    2057: "STS3235",
    2313: "STS3095",
    2569: "STS3095",
    1284: "SCS0009",
    11272: "SM8512BL",
}
MODEL_NUMBERS: dict[str, int] = {"STS3215": 777, "STS3250": 2825, "STS3235": 2057}


def model_name(model_number: int) -> str:
    return MODEL_NAMES.get(model_number, f"unknown({model_number})")


# Baud codes of the STS table (0-7); LeRobot's 5-7 are wrong per [CLI] registers.py.
BAUD_CODES: dict[int, int] = {
    0: 1_000_000,
    1: 500_000,
    2: 250_000,
    3: 128_000,
    4: 115_200,
    5: 76_800,
    6: 57_600,
    7: 38_400,
}
BAUD_TO_CODE: dict[int, int] = {v: k for k, v in BAUD_CODES.items()}
