"""The wire path's servo registers (wire.server) carry the same hardware as the in-process adapter."""

from __future__ import annotations

import pytest

from uamflight.backends.feetech import codec
from uamflight.backends.feetech import registers as regs
from uamflight_sim.scenario import load_scenario
from uamflight_sim.wire.server import RAD_PER_STEP, MavlinkBridge

pytestmark = pytest.mark.sitl


def test_present_current_and_position_come_from_the_simulated_servos(vehicle) -> None:  # type: ignore[no-untyped-def]
    sc = load_scenario("hardware")
    bridge = MavlinkBridge(vehicle, sc, port=9)  # the emulator is built, not started: no pty, no traffic
    try:
        core = bridge.core
        core.run_for(0.5)
        _, q, qd, cur = core.out_arms[-1]
        bridge._servo_bus(q, qd, cur)
        assert bridge.emu is not None
        for j, jt in enumerate(bridge._joints):
            mem = bridge.emu.servo(jt.id).mem
            amps = codec.decode_register(regs.PRESENT_CURRENT, mem, regs.PRESENT_CURRENT.address)
            # The sim's current is already on the 6.5 mA grid (servo_current_lsb_a): the register is exact,
            # in the servo's own sense of rotation; the driver turns it into the joint's (what the app reads).
            assert jt.direction * amps * regs.CURRENT_A_PER_COUNT == pytest.approx(cur[j], abs=1e-9)
            steps = codec.decode_register(regs.PRESENT_POSITION, mem, regs.PRESENT_POSITION.address)
            back = jt.offset + jt.direction * (steps - regs.CENTER_STEPS) * RAD_PER_STEP / jt.ratio
            assert back == pytest.approx(
                q[j], abs=1e-9
            )  # what the app reads: the encoder, zero error included
        assert any(abs(c) > 0.05 for c in cur)  # the arms hold against gravity: real currents, not zeros
    finally:
        bridge.close()
