"""The modes of the simulated PX4: its own vocabulary, mapped to the app's FlightMode by the adapters."""

from __future__ import annotations

from typing import Literal

#: "failsafe" is COM_OBL_RC_ACT's hold-then-land after an offboard loss.
Mode = Literal["disarmed", "takeoff", "hold", "offboard", "failsafe", "land"]
