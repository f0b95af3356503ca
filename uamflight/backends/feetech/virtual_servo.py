"""One virtual Feetech STS servo: its memory table, its motion, its faults (`emulator.py` serves them).

Positions given and modelled are the actual (mechanical) ones; a servo reports, as a real STS does,
Present_Position = actual - Homing_Offset (register 31), and takes its goals in that frame too.
EEPROM writes take effect at once; they persist (survive `power_cycle`) only if made while Lock = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

from uamflight.backends.feetech import codec
from uamflight.backends.feetech import registers as regs

MAX_SPEED_STEPS_S = 3400.0  # what an STS reaches with Goal_Speed 0 ([LNX])
_READ_ONLY = frozenset(range(0, 5)) | frozenset(range(56, 71))


@dataclass
class ServoFaults:
    silent: bool = False
    corrupt_replies: int = 0  # the next N replies get a wrong checksum
    delay_s: float = 0.0  # extra delay before each reply
    error_bits: int = 0  # reported in every status packet and in register 65


class VirtualServo:
    def __init__(self, servo_id: int, model_number: int = 777, firmware: tuple[int, int] = (3, 10)) -> None:
        m = bytearray(256)
        m[0], m[1] = firmware
        m[3:5] = model_number.to_bytes(2, "little")
        m[5] = servo_id
        m[8] = 1  # reply to every instruction
        m[11:13] = (4095).to_bytes(2, "little")
        m[13], m[14], m[15] = 70, 140, 40
        m[16:18] = (1000).to_bytes(2, "little")
        m[48:50] = (1000).to_bytes(2, "little")
        m[55] = 1  # locked
        m[62], m[63] = 120, 30  # 12.0 V, 30 degC
        self.mem = m
        self.faults = ServoFaults()
        self.external = False
        self.position_steps = float(regs.CENTER_STEPS)
        self.speed_steps_s = 0.0
        self.load_permille = 0
        self.current_counts = 0
        self.eeprom_writes = 0  # writes below address 40 while Lock = 0 (what would persist)
        self.pending_write: tuple[int, bytes] | None = None  # REG_WRITE buffer, applied by ACTION
        self.eeprom = bytearray(m[: regs.EEPROM_END_ADDRESS])  # what survives a power cycle
        self._store(self.mem)

    @property
    def servo_id(self) -> int:
        return self.mem[5]

    def goal(self) -> tuple[int, int]:
        return (
            codec.decode_register(regs.GOAL_POSITION, self.mem, regs.GOAL_POSITION.address),
            codec.decode_register(regs.GOAL_SPEED, self.mem, regs.GOAL_SPEED.address),
        )

    def step(self, dt_s: float) -> None:
        """The standalone model: approach the goal at the goal speed when torque is on."""
        if self.external or dt_s <= 0.0:
            return
        if self.mem[40] == 0:
            self.speed_steps_s = 0.0
        else:
            goal, speed = self.goal()
            v = float(abs(speed)) or MAX_SPEED_STEPS_S
            err = goal + self.homing_offset() - self.position_steps  # goals are in the reported frame
            move = max(-v * dt_s, min(v * dt_s, err))
            self.position_steps += move
            self.speed_steps_s = move / dt_s
            self.current_counts = int(abs(self.speed_steps_s) * 0.05)
        self._store(self.mem)

    def homing_offset(self) -> int:
        return codec.decode_register(regs.HOMING_OFFSET, self.mem, regs.HOMING_OFFSET.address)

    def power_cycle(self) -> None:
        """EEPROM back to what persisted (the ID excepted: it keys the bus), SRAM to its power-on state."""
        self.mem[6 : regs.EEPROM_END_ADDRESS] = self.eeprom[6:]
        self.mem[40] = 0  # torque off
        self.mem[48:50] = self.mem[16:18]  # Torque_Limit from Max_Torque
        self.mem[55] = 1  # locked
        self.pending_write = None
        self._store(self.mem)

    def _store(self, m: bytearray) -> None:
        pos = max(-32767, min(32767, round(self.position_steps) - self.homing_offset()))
        spd = max(-32767, min(32767, round(self.speed_steps_s)))
        m[56:58] = codec.encode_register(regs.PRESENT_POSITION, pos)
        m[58:60] = codec.encode_register(regs.PRESENT_SPEED, spd)
        m[60:62] = codec.encode_register(regs.PRESENT_LOAD, max(-1023, min(1023, self.load_permille)))
        m[65] = self.faults.error_bits
        m[66] = 1 if abs(spd) > 0 else 0
        m[69:71] = codec.encode_register(regs.PRESENT_CURRENT, max(-32767, min(32767, self.current_counts)))

    def write(self, address: int, data: bytes) -> None:
        for i, b in enumerate(data):
            a = address + i
            if a in _READ_ONLY or a > 255:
                continue
            if a < regs.EEPROM_END_ADDRESS and a != 5 and self.mem[55] == 0:
                self.eeprom_writes += 1
                self.eeprom[a] = b
            if a != 5:  # the ID changes after the reply (see FeetechEmulator._execute)
                self.mem[a] = b
        self._store(self.mem)  # a new Homing_Offset shows in Present_Position at once
