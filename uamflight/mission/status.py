"""What the mission shows outside: a read-only status snapshot, its events, and the observer trace.

Telemetry, the watchdog and the SITL reports read these, never the mission's parts.

The event stream is a fan-out to bounded per-subscriber queues that drop their oldest event when full
(and count it). Publishing is one deque append on the mission's task: it cannot block, cannot raise, and
runs no consumer code, so a slow or failing consumer (a stuck Zenoh publisher) can never slow or break
the flight. A callback list would run the consumers' code inside the mission's tick. Drop-oldest rather
than drop-newest: a consumer that catches up wants the latest state (the plan, the outcome) most. The
bound is far above what a flight produces (a few dozen events), so in practice nothing is dropped.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

from uamflight.mission.result import ContactRecord, Outcome, PhaseName, RejectedContact
from uamflight.model.landing import LandingPlan
from uamflight.model.surface import Plane
from uamflight.ports import ArmsSample, Vec3, VehicleState
from uamflight.reasons import Reason

EVENT_QUEUE_SIZE = 256  # per subscriber


@dataclass(frozen=True)
class PhaseBegan:
    t_s: float
    name: PhaseName


@dataclass(frozen=True)
class ContactRegistered:
    t_s: float  # mission time it was accepted
    contact: ContactRecord  # a copy: the result's own record stays the mission's


@dataclass(frozen=True)
class ContactRejected:
    t_s: float
    rejected: RejectedContact


@dataclass(frozen=True)
class PlaneEstimated:
    t_s: float
    plane: Plane


@dataclass(frozen=True)
class LandingPlanned:
    t_s: float
    plan: LandingPlan


@dataclass(frozen=True)
class MissionEnded:
    t_s: float
    outcome: Outcome
    reason: Reason | str
    message: str


MissionEvent = (
    PhaseBegan | ContactRegistered | ContactRejected | PlaneEstimated | LandingPlanned | MissionEnded
)


class EventQueue:
    """One subscriber's events, oldest first; `dropped` counts the ones pushed out by newer ones."""

    def __init__(self, maxlen: int = EVENT_QUEUE_SIZE) -> None:
        self._items: deque[MissionEvent] = deque(maxlen=maxlen)
        self.dropped = 0

    def put(self, event: MissionEvent) -> None:
        if len(self._items) == self._items.maxlen:
            self.dropped += 1
        self._items.append(event)  # a full deque drops its oldest

    def drain(self) -> list[MissionEvent]:
        """Everything queued since the last drain."""
        out = list(self._items)
        self._items.clear()
        return out


class EventFeed:
    """The mission's side: `publish` never blocks, never raises, runs no subscriber code."""

    def __init__(self) -> None:
        self._queues: list[EventQueue] = []

    def subscribe(self, maxlen: int = EVENT_QUEUE_SIZE) -> EventQueue:
        """A new queue of the events from now on (subscribe before the run to see all of them)."""
        q = EventQueue(maxlen)
        self._queues.append(q)
        return q

    def publish(self, event: MissionEvent) -> None:
        for q in self._queues:
            q.put(event)


@dataclass(frozen=True)
class MissionStatus:
    """A snapshot of the running mission (copied values: holding one changes nothing)."""

    t_s: float  # mission clock
    phase: PhaseName | Literal["idle"]  # "idle" before preflight
    outcome: Outcome | Literal[""]  # "" until the run has returned
    reason: Reason | str
    vehicle: VehicleState  # the flight port's latest estimate
    last_beat_s: float  # the mission's heartbeat (-inf before the first): the watchdog's input
    streaming: bool  # the setpoint stream is going out (heartbeat fresh)
    setpoints_sent: int
    detector_armed: bool
    tau_body_nm: Vec3  # the observer's residual
    arms: ArmsSample | None  # the latest joint sample
    contacts: int
    rejected: int
    counters: Mapping[str, int]  # the pipeline's: gyro samples, dropped, events dropped, ...


@dataclass(frozen=True)
class ObserverTrace:
    """The decimated observer history (50 Hz): residual and detector state, for the figures."""

    t_s: tuple[float, ...]
    tau_nm: tuple[Vec3, ...]
    armed: tuple[bool, ...]
