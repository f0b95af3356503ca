"""PX4's `custom_mode` encoding, shared by the client (backends.mavsdk) and the simulated PX4 (sim).

custom_mode = main << 16 | sub << 24 (PX4's px4_custom_mode.h; MAVSDK's core/px4_custom_mode.hpp).
Plain constants, no MAVSDK import: this module sits beside the `mavsdk` adapter package rather than in
it because that package's __init__ imports MAVSDK, which the simulator does not need.
"""

from __future__ import annotations

PX4_MAIN_POSCTL, PX4_MAIN_AUTO, PX4_MAIN_OFFBOARD = 3, 4, 6
PX4_SUB_TAKEOFF, PX4_SUB_LOITER, PX4_SUB_LAND = 2, 3, 6


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """The HEARTBEAT custom_mode of PX4 main mode `main` and auto sub mode `sub`."""
    return (main << 16) | (sub << 24)


def px4_main_sub(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a HEARTBEAT custom_mode: the inverse of px4_custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


__all__ = [
    "PX4_MAIN_AUTO",
    "PX4_MAIN_OFFBOARD",
    "PX4_MAIN_POSCTL",
    "PX4_SUB_LAND",
    "PX4_SUB_LOITER",
    "PX4_SUB_TAKEOFF",
    "px4_custom_mode",
    "px4_main_sub",
]
