"""The mission's result as it is built: the one writer of what the run reports, publishing as it goes."""

from __future__ import annotations

from dataclasses import replace

from uamflight.mission.result import ContactRecord, MissionResult, PhaseName, RejectedContact
from uamflight.mission.status import (
    ContactRegistered,
    ContactRejected,
    EventFeed,
    LandingPlanned,
    MissionEnded,
    PhaseBegan,
    PlaneEstimated,
)
from uamflight.model.landing import LandingPlan
from uamflight.model.surface import Plane
from uamflight.ports import Clock, Vec3


class MissionRecord:
    """Phases, contacts, rejections, the plane and the plan go into `result` through here, each an event.

    The plain fields (bias, touched_down, disarmed, the message's notes) are set on `result` directly:
    nothing outside waits for them before the outcome.
    """

    def __init__(self, clock: Clock, feed: EventFeed) -> None:
        self.result = MissionResult()
        self._clock = clock
        self._feed = feed

    def begin(self, name: PhaseName) -> float:
        now = self._clock.now()
        self.result.begin(name, now)
        self._feed.publish(PhaseBegan(now, name))
        return now

    def end_open_phase(self) -> None:
        self.result.end_open_phase(self._clock.now())

    def points(self) -> list[Vec3]:
        return [c.point_world_m for c in self.result.contacts]

    def add_contact(self, rec: ContactRecord) -> None:
        self.result.contacts.append(rec)
        self._feed.publish(ContactRegistered(self._clock.now(), replace(rec)))

    def reject(self, t_s: float, why: str, tau_nm: Vec3) -> None:
        r = RejectedContact(t_s, why, tau_nm)
        self.result.rejected.append(r)
        self._feed.publish(ContactRejected(self._clock.now(), replace(r)))

    def set_plane(self, plane: Plane) -> None:
        self.result.plane = plane
        self._feed.publish(PlaneEstimated(self._clock.now(), plane))

    def set_plan(self, plan: LandingPlan) -> None:
        self.result.plan = plan
        self._feed.publish(LandingPlanned(self._clock.now(), plan))

    def ended(self) -> None:
        res = self.result
        self._feed.publish(MissionEnded(self._clock.now(), res.outcome, res.reason, res.message))
