"""Exact replay of our own flight logs: the flight's scalar pipeline, fed the logged samples in order.

The MCAP holds every raw input in the order the pipeline consumed it, plus when the detector was armed
and when the bias was calibrated (`raw/detector`). Feeding the same spike filter, scalar observer,
detector and confirmer the same calls in the same order reproduces the flight's contacts and plane bit
for bit with unchanged parameters, and shows what changed parameters would have done in the same flight.
Not reproduced: which arm was probing (an event on the idle arm counts here), and the servo-lag channel
(blocked contacts, and torque contacts it confirmed before the residual did).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from uamflight.config import MissionConfig, VehicleConfig
from uamflight.errors import ModelError
from uamflight.model.contact import (
    ContactConfirmer,
    ContactDetector,
    ContactEvent,
    contact_point_world,
    localize,
)
from uamflight.model.frames import quat_to_matrix
from uamflight.model.gyro_filter import RateStepFilter
from uamflight.model.observer import MomentumObserver
from uamflight.model.surface import Plane, fit_plane, plane_from_two_points_and_axis
from uamflight.telemetry.log import read_log

Vec3 = tuple[float, float, float]


def has_detector_markers(path: str | Path) -> bool:
    return any(m.topic == "raw/detector" for m in read_log(path).messages)


def _dir(cfg: MissionConfig, side: str) -> Vec3:
    dx, dy, dz = cfg.probing.direction_body
    if side == "left":
        dy = -dy  # mirrored, as the mission probes
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    return (dx / n, dy / n, dz / n)


def _contact(side: str, ev: ContactEvent, point: Vec3) -> dict[str, Any]:
    return {"arm": side, "t_s": ev.t_s, "point_world_m": list(point), "tau_nm": list(ev.tau_nm)}


def replay_exact(path: str | Path, vehicle: VehicleConfig, cfg: MissionConfig) -> dict[str, Any]:
    """Re-run observer, detector, localization and plane fit on a flight log, in the logged order."""
    contents = read_log(path)
    obs = MomentumObserver.from_config(vehicle, cfg.observer)
    det = ContactDetector(cfg.detector)
    flt = RateStepFilter.from_config(cfg.gyro_filter, cfg.observer.max_gap_s)
    conf = ContactConfirmer.from_config(cfg.probing, cfg.detector)
    # A localized contact waiting for the confirmer's verdict on its event: (event, arm, point).
    awaiting: tuple[ContactEvent, str, Vec3] | None = None
    dirs = {s: _dir(cfg, s) for s in ("right", "left")}
    arms: dict[str, Any] | None = None
    pending: tuple[ContactEvent, dict[str, Any] | None] | None = None
    contacts: list[dict[str, Any]] = []
    rejected: list[dict[str, Any]] = []
    points: list[Vec3] = []
    last_R: Any = None
    samples = 0
    for m in contents.messages:
        d = m.data
        if m.topic == "raw/motors":
            obs.set_motors(d["t_s"], tuple(d["u"]))
        elif m.topic == "raw/arms":
            arms = d
            r, left = d["right"], d["left"]
            obs.set_arms(
                d["t_s"],
                tuple(r["q_rad"]),
                tuple(r["qdot_rad_s"]),
                tuple(left["q_rad"]),
                tuple(left["qdot_rad_s"]),
            )
        elif m.topic == "raw/gyro":
            samples += 1
            w = d["w_body_rad_s"]
            if flt is not None and not flt.accept(d["t_s"], w[0], w[1], w[2]):
                continue
            tau = obs.update(d["t_s"], w[0], w[1], w[2])
            ev = det.update(d["t_s"], tau)
            if conf.pending:
                conf.update(d["t_s"], tau)
            if ev is not None:
                conf.start(ev)
                pending = (ev, arms)  # localized with the pose logged right after this sample
            if awaiting is not None and conf.event is awaiting[0] and conf.verdict is not None:
                ev_a, side, point = awaiting
                awaiting = None
                if conf.verdict:
                    points.append(point)
                    contacts.append(_contact(side, ev_a, point))
                else:
                    rejected.append({"t_s": ev_a.t_s, "why": "unconfirmed"})
        elif m.topic == "raw/pose" and pending is not None:
            ev, a = pending
            pending = None
            last_R = quat_to_matrix(tuple(d["q_wxyz"]))
            if a is None:
                rejected.append({"t_s": ev.t_s, "why": "no_joint_state"})
                continue
            joints = {s: (tuple(a[s]["q_rad"]), tuple(a[s]["qdot_rad_s"])) for s in ("right", "left")}
            loc = localize(ev.tau_nm, joints, vehicle, dirs, cfg.localization)  # type: ignore[arg-type]
            if loc.side is None or loc.p_e_body_m is None:
                rejected.append({"t_s": ev.t_s, "why": "unlocalized"})
                continue
            p = contact_point_world(tuple(d["pos_ned_m"]), last_R, loc.p_e_body_m)
            point = (float(p[0]), float(p[1]), float(p[2]))
            if any(math.dist(q, point) < cfg.localization.min_point_separation_m for q in points):
                rejected.append({"t_s": ev.t_s, "why": "too_close_to_previous"})
                continue
            awaiting = (ev, loc.side, point)
            if conf.event is ev and conf.verdict is not None:  # no confirmation (confirm_s = 0)
                awaiting = None
                points.append(point)
                contacts.append(_contact(loc.side, ev, point))
        elif m.topic == "raw/detector":
            kind = d["event"]
            if kind in ("arm", "disarm"):
                conf.cancel()  # as the pipeline: a verdict still pending is never given
                awaiting = None
            if kind == "arm":
                det.arm(d["t_s"])
            elif kind == "disarm":
                det.disarm()
            elif kind == "bias_begin":
                obs.begin_bias()
            elif kind == "bias_end":
                obs.end_bias()
    plane: Plane | None = None
    error = None
    if len(points) >= cfg.landing.min_contacts:
        try:
            if len(points) >= 3:
                plane = fit_plane(np.array(points))
            else:
                plane = plane_from_two_points_and_axis(
                    points[0], points[1], (float(last_R[0, 0]), float(last_R[1, 0]), 0.0)
                )
        except ModelError as exc:
            error = str(exc)
    return {
        "source": "mcap",
        "mode": "exact",
        "samples": samples,
        "gyro_dropped": 0 if flt is None else flt.dropped,
        "truncated_log": contents.truncated,
        "bias_nm": list(obs.bias),
        "contacts": contacts,
        "rejected_contacts": rejected,
        "surface": None
        if plane is None
        else {
            "normal_ned": list(plane.normal),
            "incline_deg": plane.incline_deg,
            "heading_deg": plane.downhill_heading_deg,
            "residual_m": plane.residual_rms_m,
            "n_points": plane.n_points,
        },
        "surface_error": error,
    }
