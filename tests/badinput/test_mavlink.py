"""MAVLink garbage on the sim bridge's port: `uamflight_sim.wire.mavlink.link.Px4Link.receive`, the bridge's
datagram handler.

Random bytes, mutated valid frames and well-formed messages with hostile fields (NaN, inf, out-of-range
indices, unknown commands) are dropped or answered (COMMAND_ACK with a refusal); the handler never raises,
the autopilot state stays finite, and the link keeps working for a valid command afterwards.
"""

from __future__ import annotations

import math
import socket
from collections.abc import Iterator
from types import SimpleNamespace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mav

from uamflight.config import load_vehicle
from uamflight_sim.px4.autopilot import Autopilot
from uamflight_sim.wire.mavlink.link import Px4Link

VEHICLE = load_vehicle()


class _Sink:
    def write(self, buf: bytes) -> None:
        pass


def _gcs() -> mav.MAVLink:
    return mav.MAVLink(_Sink(), srcSystem=245, srcComponent=190)


SOCK = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)


def _new_link() -> Px4Link:
    # The link only needs the autopilot and the sim (and estimate) time; replies go to the discard port.
    core = SimpleNamespace(ap=Autopilot(VEHICLE, 1000), t_s=0.0, est_t_s=0.0)
    return Px4Link(core, SOCK, ("127.0.0.1", 9))  # type: ignore[arg-type]


@pytest.fixture
def link() -> Iterator[Px4Link]:
    yield _new_link()


def _finite_state(link: Px4Link) -> None:
    ap = link.ap
    assert all(math.isfinite(v) for v in (*ap.sp_vec, ap.sp_yaw)), (ap.sp_vec, ap.sp_yaw)
    assert all(math.isfinite(v) for v in (*ap.hold_pos, ap.hold_yaw, ap.takeoff_z, *ap.u)), (
        ap.hold_pos,
        ap.takeoff_z,
        ap.u,
    )


def _works_afterwards(link: Px4Link) -> None:
    before = link.rec.received
    link.receive(
        _gcs().command_long_encode(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0).pack(_gcs())
    )
    assert link.rec.received == before + 1


@settings(max_examples=400, deadline=None)
@given(data=st.binary(max_size=600))
def test_random_bytes_are_dropped(data: bytes) -> None:
    link = _new_link()
    link.receive(data)
    _works_afterwards(link)


def _valid_frames() -> list[bytes]:
    g = _gcs()
    return [
        g.heartbeat_encode(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(g),
        g.command_long_encode(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0).pack(g),
        g.set_position_target_local_ned_encode(
            0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b110111111000, 1, 2, -3, 0, 0, 0, 0, 0, 0, 0, 0
        ).pack(g),
        g.param_request_read_encode(1, 1, b"COM_OF_LOSS_T", -1).pack(g),
    ]


@settings(max_examples=400, deadline=None)
@given(
    which=st.integers(0, 3),
    flips=st.lists(st.tuples(st.integers(0, 200), st.integers(1, 255)), max_size=6),
    cut=st.integers(0, 80),
)
def test_mutated_frames_are_dropped_or_handled(which: int, flips: list[tuple[int, int]], cut: int) -> None:
    link = _new_link()
    raw = bytearray(_valid_frames()[which])
    for i, x in flips:
        raw[i % len(raw)] ^= x
    link.receive(bytes(raw[: len(raw) - cut % len(raw)] if cut else raw))
    _works_afterwards(link)


HOSTILE = [math.nan, math.inf, -math.inf, 1e38, -1e38, 0.0, -1.0, 2.0**31, 1e-45]
COMMANDS = [
    mav.MAV_CMD_COMPONENT_ARM_DISARM,
    mav.MAV_CMD_NAV_TAKEOFF,
    mav.MAV_CMD_NAV_LAND,
    mav.MAV_CMD_DO_SET_MODE,
    mav.MAV_CMD_SET_MESSAGE_INTERVAL,
    mav.MAV_CMD_REQUEST_MESSAGE,
    mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    31000,  # a command nobody implements
]


@pytest.mark.parametrize("cmd", COMMANDS)
@pytest.mark.parametrize("value", HOSTILE, ids=[repr(v) for v in HOSTILE])
@pytest.mark.parametrize("state", ["disarmed", "on-ground", "in-air"])
def test_command_long_with_hostile_params(cmd: int, value: float, state: str) -> None:
    g = _gcs()
    for slot in range(7):
        link = _new_link()  # one per slot: an accepted command (a take-off) would change what the next meets
        if state != "disarmed":
            link.ap.arm(
                0.0
            )  # armed on the ground: a take-off is accepted, so its altitude check is exercised
        if state == "in-air":
            link.ap.landed = False  # the refusals that depend on it (disarm, takeoff) are exercised
        params = [0.0] * 7
        params[slot] = value
        link.receive(g.command_long_encode(1, 1, cmd, 0, *params).pack(g))
        _finite_state(link)
        _works_afterwards(link)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=repr)
@pytest.mark.parametrize("mask", [0b100111111000, 0b100111000111], ids=["position", "velocity"])
def test_a_hostile_yaw_with_a_valid_setpoint_keeps_the_previous_yaw(
    link: Px4Link, value: float, mask: int
) -> None:
    # Bit 10 clear: the yaw field is used. The setpoint itself is valid, so only the yaw check can drop it.
    link.ap.arm(0.0)
    g = _gcs()
    link.receive(
        g.set_position_target_local_ned_encode(
            0, 1, 1, mav.MAV_FRAME_LOCAL_NED, mask, 1, 2, -3, 0.1, 0.2, -0.3, 0, 0, 0, value, 0
        ).pack(g)
    )
    assert link.rec.setpoints == 1
    assert link.ap.sp_yaw == 0.0
    _finite_state(link)


def _f32(v: float) -> float:
    import struct  # here, not at the top: another branch edits this file's imports

    return float(struct.unpack("<f", struct.pack("<f", v))[0])  # MAVLink carries the fields as float32


@pytest.mark.parametrize("value", HOSTILE, ids=[repr(v) for v in HOSTILE])
@pytest.mark.parametrize("mask", [0b110111111000, 0b110111000111, 0b110000111111, 0, 0xFFFF])
def test_setpoints_with_hostile_values_never_reach_the_autopilot_as_non_finite(
    link: Px4Link, value: float, mask: int
) -> None:
    link.ap.arm(0.0)
    before = (link.ap.sp_kind, link.ap.sp_vec, link.ap.sp_yaw, link.rec.setpoints)
    g = _gcs()
    link.receive(
        g.set_position_target_local_ned_encode(
            0,
            1,
            1,
            mav.MAV_FRAME_LOCAL_NED,
            mask,
            value,
            value,
            value,
            value,
            value,
            value,
            0,
            0,
            0,
            value,
            value,
        ).pack(g)
    )
    _finite_state(link)
    # What the bridge must do, from the MAVLink type_mask bits (0 = use the field): position (bits 0-2)
    # first, else velocity (bits 3-5), else an acceleration/force setpoint it does not fly.
    kind = "position" if not mask & 0b111 else "velocity" if not mask & 0b111000 else None
    v32 = _f32(value)
    if kind is None or not math.isfinite(v32):
        # Dropped: the autopilot keeps its previous setpoint and no setpoint is counted.
        assert (link.ap.sp_kind, link.ap.sp_vec, link.ap.sp_yaw, link.rec.setpoints) == before
    else:
        # A finite value is taken as sent, even 1e38 m: the bridge checks finiteness, not plausibility
        # (PX4 does not bound an offboard setpoint either; the mission's own setpoints are bounded).
        assert (link.ap.sp_kind, link.ap.sp_vec) == (kind, (v32, v32, v32))
        assert link.rec.setpoints == before[3] + 1
        yaw_used = not mask & 0x400  # bit 10 clear: the yaw field is used
        assert link.ap.sp_yaw == (v32 if yaw_used else before[2])
    _works_afterwards(link)


PARAM_NAMES = [b"", b"COM_OF_LOSS_T", b"NOPE", b"\xff\xfe\xfd", b"A" * 16, b"\x00COM"]


@pytest.mark.parametrize("name", PARAM_NAMES, ids=[n[:6].hex() or "empty" for n in PARAM_NAMES])
@pytest.mark.parametrize("value", HOSTILE, ids=[repr(v) for v in HOSTILE])
def test_param_messages_with_hostile_fields(link: Px4Link, name: bytes, value: float) -> None:
    g = _gcs()
    link.receive(g.param_set_encode(1, 1, name, value, mav.MAV_PARAM_TYPE_REAL32).pack(g))
    for index in (-1, 0, 5, 32767, -32768):
        link.receive(g.param_request_read_encode(1, 1, name, index).pack(g))
    link.receive(g.param_request_list_encode(1, 1).pack(g))
    assert all(math.isfinite(v) for v in link.params.values())
    assert math.isfinite(link.ap.params.offboard_timeout_s)
    _works_afterwards(link)
