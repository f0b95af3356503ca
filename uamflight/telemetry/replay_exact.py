"""Exact replay of our own flight logs: the flight's contact pipeline, fed the logged samples in order.

The MCAP holds every raw input in the order the pipeline consumed it (the gyro with the pose read beside
it, the motors, the arms with their currents), when the detector was armed and the bias calibrated
(`raw/detector`), and what the blocked and load channels saw of each stroke (`raw/stroke`: which arm
probed along which direction, the end-effector on each mission tick, where the arm stopped advancing).
Feeding the same `ContactPipeline`, `register_contact`, `register_load`, `BlockedChannel` and
`estimate_plane` (uamflight.model) the same calls in the same order reproduces the flight's contacts
(torque, load and blocked, and how each was confirmed) and plane with unchanged parameters, and shows
what changed parameters would have done with the same inputs. A log without `raw/stroke` (older flights)
replays with both arms taken as probing and no blocked or load channel.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from uamflight.config import ARM_SIDES, ArmSide, MissionConfig, VehicleConfig
from uamflight.errors import ModelError
from uamflight.model.blocked import BlockedChannel
from uamflight.model.contact import ContactEvent
from uamflight.model.frames import FloatArray, Quat, quat_to_matrix, remove_level
from uamflight.model.load import LoadEvent
from uamflight.model.pipeline import ContactPipeline
from uamflight.model.registration import (
    Contact,
    Joints,
    Rejection,
    register_blocked,
    register_contact,
    register_load,
)
from uamflight.model.roof_estimate import PlaneContact, estimate_roof
from uamflight.model.surface import Plane
from uamflight.telemetry.log import read_log

Vec3 = tuple[float, float, float]


def has_detector_markers(path: str | Path) -> bool:
    return any(m.topic == "raw/detector" for m in read_log(path).messages)


def _v(x: Any) -> Vec3:
    return (float(x[0]), float(x[1]), float(x[2]))


def _contact(c: Contact, confirmed_t_s: float | None, by: str) -> dict[str, Any]:
    return {
        "arm": c.arm,
        "t_s": c.t_s,
        "onset_t_s": c.onset_t_s,
        "point_world_m": list(c.point_world_m),
        "tau_nm": list(c.tau_nm),
        "angle_deg": c.angle_deg,
        "method": c.method,
        "confirmed_t_s": confirmed_t_s,
        "confirmed_by": by,
        "force_estimate_n": c.force_n,
    }


class _Replay:
    """The mission's side of one flight, as far as contacts go: strokes, registration, confirmation."""

    def __init__(self, vehicle: VehicleConfig, cfg: MissionConfig, strokes_logged: bool) -> None:
        self.vehicle, self.cfg = vehicle, cfg
        self.pipe = ContactPipeline(vehicle, cfg)
        self.strokes_logged = strokes_logged
        self.active: list[ArmSide] = [] if strokes_logged else list(ARM_SIDES)
        self.channels: dict[str, BlockedChannel] = {}
        self.joints: Joints | None = None
        self.detected: tuple[ContactEvent, Joints | None] | None = None  # waits for its pose
        self.awaiting: tuple[Contact, ContactEvent] | None = (
            None  # registered, waits for the confirmer's verdict
        )
        self.awaiting_load: tuple[Contact, LoadEvent] | None = None  # a load contact waiting for its verdict
        self.done = False  # the stroke took its contact: nothing counts until the detector is re-armed
        self.stroke_begun = False  # the next arming is a stroke's start (ContactDetector.arm's quiet start)
        self.contacts: list[dict[str, Any]] = []
        self.rejected: list[dict[str, Any]] = []
        self.points: list[Vec3] = []
        self.plane_contacts: list[PlaneContact] = []
        # The log has no planning instant: the pose of the last contact stands for the planning pose (the
        # incline does not depend on it).
        self.R_plan: FloatArray | None = None
        self.last_pos_ned_m: Vec3 = (0.0, 0.0, 0.0)
        self.level_q: Quat = (1.0, 0.0, 0.0, 0.0)  # the flight's pad level (surface.level_from_ground)

    def take(self, c: Contact, confirmed_t_s: float | None, by: str) -> None:
        self.contacts.append(_contact(c, confirmed_t_s, by))
        self.points.append(c.point_world_m)
        self.plane_contacts.append(
            PlaneContact(c.arm, c.point_world_m, c.p_e_body_m, c.q_rad, c.q_wxyz, c.tau_nm)
        )
        self.awaiting, self.awaiting_load, self.done = None, None, True

    def reject(self, t_s: float, why: str) -> None:
        self.rejected.append({"t_s": t_s, "why": why})

    def gyro(self, d: dict[str, Any]) -> None:
        w = d["w_body_rad_s"]
        _, _, ev, verdict = self.pipe.on_gyro(d["t_s"], w[0], w[1], w[2])
        a = self.awaiting
        if a is not None:
            if ev is not None:  # a newer event took the confirmer over: the mission reads False
                self._unconfirmed(a[0])
            elif verdict is not None:
                if verdict:
                    self.take(a[0], self.pipe.confirmer.decided_t_s, "residual")
                else:
                    self._unconfirmed(a[0])
            return
        if ev is not None and not self.done:
            self.detected = (ev, self.joints)  # localized with the pose logged right after this sample

    def _unconfirmed(self, c: Contact) -> None:
        self.reject(c.t_s, "unconfirmed")
        self.awaiting, self.done = None, True  # the mission re-arms: the events queued meanwhile are dropped

    def arms(self, d: dict[str, Any]) -> None:
        """One joint sample (after `set_arms` took it): the load channel, as the mission's arms task."""
        pipe = self.pipe
        if not pipe.load_armed:
            return
        ev, verdict = pipe.on_currents(
            d["t_s"], _v(d["right"]["q_rad"]), _v(d["right"]["current_a"]), _v(d["left"]["q_rad"]),
            _v(d["left"]["current_a"]),
        )  # fmt: skip
        a = self.awaiting_load
        if a is not None and verdict is not None and pipe.load_confirmer.event is a[1]:
            if verdict:
                self.take(a[0], pipe.load_confirmer.decided_t_s, "load")
            else:
                why = pipe.load_confirmer.why or "load_unconfirmed"
                self.reject(a[1].t_s, why)
                self.awaiting_load = None
        if ev is None or self.done or pipe.pose is None:
            return
        pos, q_raw = pipe.pose
        got = register_load(
            ev, pos, remove_level(q_raw, self.level_q), pipe.tau_nm, self.cfg, self.active, self.points
        )
        if isinstance(got, Rejection):
            self.reject(got.t_s, got.why)
        elif verdict:  # no confirmation window
            self.take(got, ev.t_s, "load")
        else:
            self.awaiting_load = (got, ev)

    def pose(self, d: dict[str, Any]) -> None:
        w, x, y, z = (float(v) for v in d["q_wxyz"])
        if self.pipe.load_armed:
            self.pipe.set_pose(d["t_s"], _v(d["pos_ned_m"]), _v(d["vel_ned_m_s"]), (w, x, y, z))
        if self.detected is None:
            return
        ev, joints = self.detected
        self.detected = None
        q = remove_level((w, x, y, z), self.level_q)
        self.R_plan = quat_to_matrix(q)
        self.last_pos_ned_m = _v(d["pos_ned_m"])
        got = register_contact(
            ev,
            joints,
            _v(d["pos_ned_m"]),
            q,
            self.vehicle,
            self.cfg,
            self.active,
            self.points,
        )
        if isinstance(got, Rejection):
            self.reject(got.t_s, got.why)
            return
        conf = self.pipe.confirmer
        if conf.event is ev and conf.verdict:  # no confirmation window (probing.confirm_s = 0)
            self.take(got, None, "")
        else:
            self.awaiting = (got, ev)

    def stroke(self, d: dict[str, Any]) -> None:
        side: ArmSide = d["side"]
        if d["event"] == "begin":
            self.active.append(side)
            self.channels[side] = BlockedChannel(self.cfg.probing, _v(d["p_ee_body_m"]), _v(d["dir_body"]))
            self.pipe.arm_load(d["t_s"], side, _v(d["dir_body"]))
            self.stroke_begun = True
            return
        if d["event"] == "end":
            self.pipe.end_load(side)
            a = self.awaiting_load
            if a is not None and a[1].side == side:
                self.reject(a[1].t_s, "load_unconfirmed")  # as the mission: the stroke ended first
                self.awaiting_load = None
            return
        ch = self.channels.get(side)
        tau = self.pipe.tau_nm
        if (
            ch is None
            or self.done
            or not ch.update(d["t_s"], _v(d["p_ee_world_m"]), _v(d["p_ee_body_m"]), tau)
        ):
            return
        onset = d["t_s"] if ch.pressed or ch.still_since_s is None else ch.still_since_s
        q_rad, q_wxyz = d.get("q_rad"), d.get("q_wxyz")
        got = register_blocked(
            side, d["t_s"], onset, _v(d["p_ee_world_m"]), _v(d["p_ee_body_m"]), tau, self.cfg, self.points,
            q_rad=None if q_rad is None else _v(q_rad),
            q_wxyz=None if q_wxyz is None else (float(q_wxyz[0]), *_v(q_wxyz[1:])),
        )  # fmt: skip
        if got is None:
            return
        if self.awaiting is None:
            self.take(got, None, "")
        else:
            self.take(self.awaiting[0], d["t_s"], "blocked")

    def detector(self, d: dict[str, Any]) -> None:
        kind = d["event"]
        if kind == "arm":
            self.pipe.arm(d["t_s"], self.stroke_begun)
            self.stroke_begun = False
            self.detected = self.awaiting = None
            self.done = False
        elif kind == "disarm":
            self.pipe.disarm()
            self.detected = self.awaiting = self.awaiting_load = None
            if self.strokes_logged:
                self.active, self.channels = [], {}
        elif kind == "bias_begin":
            self.pipe.begin_bias()
        elif kind == "bias_end":
            self.pipe.end_bias()
        elif kind == "level":
            w, x, y, z = (float(v) for v in d["level_q_wxyz"])
            self.level_q = (w, x, y, z)


def replay_exact(path: str | Path, vehicle: VehicleConfig, cfg: MissionConfig) -> dict[str, Any]:
    """Re-run the contact pipeline, registration, blocked channel and plane on a flight log, in order."""
    contents = read_log(path)
    r = _Replay(vehicle, cfg, any(m.topic == "raw/stroke" for m in contents.messages))
    pipe = r.pipe
    for m in contents.messages:
        d = m.data
        if m.topic == "raw/gyro":
            r.gyro(d)
        elif m.topic == "raw/pose":
            r.pose(d)
        elif m.topic == "raw/motors":
            pipe.set_motors(d["t_s"], tuple(d["u"]))
        elif m.topic == "raw/arms":
            a = {s: (_v(d[s]["q_rad"]), _v(d[s]["qdot_rad_s"])) for s in ARM_SIDES}
            if pipe.set_arms(d["t_s"], a["right"][0], a["right"][1], a["left"][0], a["left"][1]):
                r.joints = a
                r.arms(d)
        elif m.topic == "raw/stroke":
            r.stroke(d)
        elif m.topic == "raw/detector":
            r.detector(d)
    plane: Plane | None = None
    error = None
    if len(r.points) >= cfg.landing.min_contacts and r.points:
        R = np.eye(3) if r.R_plan is None else r.R_plan
        try:
            est = estimate_roof(r.plane_contacts, vehicle, cfg.surface, R, r.last_pos_ned_m)
        except ModelError as exc:
            error = str(exc)
        else:
            plane = est.plane
            for o in est.outliers:  # as the flight's summary marks them
                r.contacts[o.index]["outlier_distance_m"] = o.distance_m
    return {
        "source": "mcap",
        "mode": "exact",
        "samples": pipe.samples,
        "gyro_dropped": pipe.counters()["gyro_dropped"],
        "truncated_log": contents.truncated,
        "bias_nm": list(pipe.observer.bias),
        "contacts": r.contacts,
        "rejected_contacts": r.rejected,
        "surface": None
        if plane is None
        else {
            "normal_ned": list(plane.normal),
            "incline_deg": plane.incline_deg,
            "heading_deg": plane.downhill_heading_deg,
            "residual_m": plane.residual_rms_m,
            "n_points": plane.n_points,
            "incline_ci95_deg": plane.incline_ci95_deg,
            "outliers": list(plane.outliers),
        },
        "surface_error": error,
    }
