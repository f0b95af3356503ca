"""The flight as a Foxglove 3-D scene: the frame tree on `/tf` and scene entities, built from the messages
the flight log already writes (state, arms, contact, surface, landing), in the log's writer process.

Frames (notes/foxglove.md section 2.3): `world` is z-up ENU, the 3-D panel's display frame; `world_ned`
hangs below it (x north, z down, the app's frames); `body` is the vehicle FRD pose in `world_ned`; each arm
is `arm_<side>/base` (the pivot) -> `link1` (q1 about x) -> `link2` (L1 on, q2 about y) -> `link3`
(L2 on, q3 about x) -> `ee` (L3 on), the chain of uamflight.model.arm regrouped as rotations. Every
message carries the flight's own time (sim time in SITL) in its header and every `timestamp`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from uamflight.config.vehicle import ARM_SIDES as SIDES
from uamflight.telemetry.messages import ArmsMsg, ContactMsg, LandingMsg, Msg, StateMsg, SurfaceMsg

if TYPE_CHECKING:
    from uamflight.config.vehicle import VehicleConfig

Json = dict[str, Any]
#: topic -> Foxglove schema name (uamflight.telemetry.foxglove_schemas.SCHEMAS)
SCENE_TOPICS = {
    "/tf": "foxglove.FrameTransforms",
    "/scene/vehicle": "foxglove.SceneUpdate",
    "/scene/contacts": "foxglove.SceneUpdate",
    "/scene/plane": "foxglove.SceneUpdate",
    "/scene/roof_true": "foxglove.SceneUpdate",
    "/scene/landing": "foxglove.SceneUpdate",
    "/scene/path": "foxglove.SceneUpdate",
}
WORLD, WORLD_NED, BODY = "world", "world_ned", "body"
_FED = frozenset({"state", "arms", "contact", "surface", "landing"})
_H = math.sqrt(0.5)
#: world (ENU) <- world_ned: a half turn about (1, 1, 0)/sqrt(2); north -> +y, down -> -z
Q_WORLD_NED = (_H, _H, 0.0, 0.0)  # x, y, z, w
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
_ZERO = {"x": 0.0, "y": 0.0, "z": 0.0}
_FOREVER = {"sec": 0, "nsec": 0}
COLORS = {
    "right": (0.90, 0.25, 0.20, 1.0),
    "left": (0.20, 0.75, 0.30, 1.0),
    "body": (0.55, 0.58, 0.62, 0.9),
    "link": (0.85, 0.85, 0.85, 1.0),
    "plane": (1.00, 0.55, 0.00, 0.45),
    "roof_true": (0.20, 0.50, 1.00, 0.30),
    "landing": (1.00, 0.85, 0.10, 0.35),
    "path": (0.35, 0.35, 0.40, 1.0),
}
LINK_DIAMETER_M = 0.015
RESTART_S = 5.0  # flight time this far backwards: a new flight, the scene starts over
PLANE_PATCH_M = 1.2
ROOF_PATCH_M = 3.0


@dataclass(frozen=True)
class TrueRoof:
    """The world's roof (SITL only): a point on it and its upward unit normal, NED."""

    point_ned_m: tuple[float, float, float]
    normal_ned: tuple[float, float, float]


def stamp(t_s: float) -> Json:
    ns = max(0, round(t_s * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _v(p: Sequence[float]) -> Json:
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}


def _q(x: float, y: float, z: float, w: float) -> Json:
    return {"x": x, "y": y, "z": z, "w": w}


def _color(name: str) -> Json:
    r, g, b, a = COLORS[name]
    return {"r": r, "g": g, "b": b, "a": a}


def _pose(p: Sequence[float], q: Json = _IDENTITY) -> Json:
    return {"position": _v(p), "orientation": q}


def z_onto(n: Sequence[float]) -> Json:
    """The quaternion turning +z onto the unit vector n (or onto -n: a thin box does not care which)."""
    x, y, z = float(n[0]), float(n[1]), float(n[2])
    if z < 0.0:
        x, y, z = -x, -y, -z
    qx, qy, qw = -y, x, 1.0 + z
    norm = math.sqrt(qx * qx + qy * qy + qw * qw)
    return _q(qx / norm, qy / norm, 0.0, qw / norm)


def _tf(ts: Json, parent: str, child: str, p: Sequence[float], q: Json) -> Json:
    return {
        "timestamp": ts,
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": _v(p),
        "rotation": q,
    }


def _entity(ts: Json, frame: str, ident: str, locked: bool = False, **primitives: list[Json]) -> Json:
    return {
        "timestamp": ts,
        "frame_id": frame,
        "id": ident,
        "lifetime": _FOREVER,
        "frame_locked": locked,
        **primitives,
    }


def _cube(p: Sequence[float], size: Sequence[float], color: str, q: Json = _IDENTITY) -> Json:
    return {"pose": _pose(p, q), "size": _v(size), "color": _color(color)}


def _sphere(p: Sequence[float], d_m: float, color: str) -> Json:
    return {"pose": _pose(p), "size": _v((d_m, d_m, d_m)), "color": _color(color)}


def _text(p: Sequence[float], text: str, color: str) -> Json:
    return {
        "pose": _pose(p),
        "billboard": True,
        "font_size": 14.0,
        "scale_invariant": True,
        "color": _color(color),
        "text": text,
    }


class SceneBuilder:
    """Feed it every logged message in order; it answers with the scene messages to write after it.

    `/tf` goes out at `tf_period_s` of flight time (on the state messages, with the latest joints); the
    entities whenever they change and again every `scene_period_s`, so a player that seeks mid-file
    still shows them; the path (a line through `path_every_s` samples, at most `path_points`) every
    `path_period_s`: each message carries the whole path (a player shows only what follows a seek).
    """

    def __init__(
        self,
        vehicle: VehicleConfig,
        *,
        tf_period_s: float = 0.05,
        scene_period_s: float = 1.0,
        path_every_s: float = 0.2,
        path_points: int = 3000,
        path_period_s: float = 2.0,
        true_roof: TrueRoof | None = None,
    ) -> None:
        self._arms = {side: vehicle.arms[side] for side in SIDES}
        self._body = vehicle.body
        self._tf_period = tf_period_s
        self._scene_period = scene_period_s
        self._true_roof = true_roof
        self._path_every = path_every_s
        self._path_period = path_period_s
        self._path: deque[Json] = deque(maxlen=path_points)  # Point3 dicts, world_ned
        self._reset()

    def _reset(self) -> None:
        self._next_tf = self._next_scene = self._next_path = self._next_path_out = -math.inf
        self._joints: dict[str, tuple[float, float, float]] = {s: (0.0, 0.0, 0.0) for s in SIDES}
        self._path.clear()
        self._contacts: list[Json] = []
        self._plane: Json | None = None
        self._landing: Json | None = None
        self._now = -math.inf

    def feed(self, topic: str, msg: Msg) -> list[tuple[str, float, Json]]:
        """(topic, t_s, message) triples to log right after `msg` (empty for most messages)."""
        if topic not in _FED:  # the raw streams, a thousand a second: nothing to build
            return []
        out: list[tuple[str, float, Json]] = []
        if msg.t_s < self._now - RESTART_S:  # a new flight (a live view outlives one SITL run)
            self._reset()
        # Events carry their own (earlier) time: stamp what they cause with the latest flight time seen,
        # so every scene topic stays ordered in time.
        t = self._now = max(self._now, msg.t_s)
        if isinstance(msg, ArmsMsg):
            self._joints = {"right": tuple(msg.right.q_rad), "left": tuple(msg.left.q_rad)}  # type: ignore[dict-item]
        elif isinstance(msg, StateMsg):
            if t >= self._next_path - 1e-9:
                self._next_path = t + self._path_every
                self._path.append(_v(msg.pos_ned_m))
            if t >= self._next_tf - 1e-9:
                self._next_tf = t + self._tf_period
                out.append(("/tf", t, self.transforms(t, msg.pos_ned_m, msg.q_wxyz)))
            if t >= self._next_scene - 1e-9:
                self._next_scene = t + self._scene_period
                out.extend(self._scene(t))
        elif isinstance(msg, ContactMsg) and msg.arm is not None and msg.point_world_m is not None:
            self._contacts.append(self._contact(t, msg))
            out.append(("/scene/contacts", t, _update(self._contacts)))
        elif isinstance(msg, SurfaceMsg):
            label = _text(_up(msg.centroid_ned_m, 0.1), f"estimated {msg.incline_deg:.1f} deg", "plane")
            self._plane = _patch(
                t, "plane/estimated", msg.centroid_ned_m, msg.normal_ned, PLANE_PATCH_M, "plane"
            )
            self._plane["texts"] = [label]
            out.append(("/scene/plane", t, _update([self._plane])))
        elif isinstance(msg, LandingMsg):
            self._landing = self._landing_entity(t, msg)
            out.append(("/scene/landing", t, _update([self._landing])))
        return out

    # --- the pieces ----------------------------------------------------------------------------------

    def transforms(self, t_s: float, pos_ned_m: Sequence[float], q_wxyz: Sequence[float]) -> Json:
        """The whole tree at t_s: world -> world_ned -> body -> each arm's link frames -> end-effectors."""
        ts = stamp(t_s)
        tfs = [
            _tf(ts, WORLD, WORLD_NED, (0.0, 0.0, 0.0), _q(*Q_WORLD_NED)),
            _tf(ts, WORLD_NED, BODY, pos_ned_m, _wxyz_to_xyzw(q_wxyz)),
        ]
        for side in SIDES:
            arm = self._arms[side]
            q1, q2, q3 = self._joints[side]
            l1, l2, l3 = arm.link_lengths_m
            f = f"arm_{side}"
            tfs += [
                _tf(ts, BODY, f"{f}/base", arm.pivot_body_m, _IDENTITY),
                _tf(ts, f"{f}/base", f"{f}/link1", (0.0, 0.0, 0.0), _axis_q(0, q1)),
                _tf(ts, f"{f}/link1", f"{f}/link2", (0.0, 0.0, -l1), _axis_q(1, q2)),
                _tf(ts, f"{f}/link2", f"{f}/link3", (0.0, 0.0, -l2), _axis_q(0, q3)),
                _tf(ts, f"{f}/link3", f"{f}/ee", (0.0, 0.0, -l3), _IDENTITY),
            ]
        return {"transforms": tfs}

    def _scene(self, t: float) -> list[tuple[str, float, Json]]:
        ts = stamp(t)
        out = [("/scene/vehicle", t, _update(self._vehicle(ts)))]
        if self._true_roof is not None:
            r = self._true_roof
            roof = _patch(t, "roof/true", r.point_ned_m, r.normal_ned, ROOF_PATCH_M, "roof_true")
            out.append(("/scene/roof_true", t, _update([roof])))
        for topic, entity in (("/scene/plane", self._plane), ("/scene/landing", self._landing)):
            if entity is not None:
                out.append((topic, t, _update([entity])))
        if self._contacts:
            out.append(("/scene/contacts", t, _update(self._contacts)))
        if self._path and t >= self._next_path_out - 1e-9:
            self._next_path_out = t + self._path_period
            line = {
                "type": 0,  # LINE_STRIP
                "pose": _pose((0.0, 0.0, 0.0)),
                "thickness": 2.0,
                "scale_invariant": True,  # pixels
                "points": list(self._path),
                "color": _color("path"),
            }
            out.append(("/scene/path", t, _update([_entity(ts, WORLD_NED, "path", lines=[line])])))
        return out

    def _vehicle(self, ts: Json) -> list[Json]:
        """The body box and the arm links, locked to their frames: /tf moves them."""
        b = self._body
        out = [
            _entity(
                ts, BODY, "body", True, cubes=[_cube((0, 0, 0), (b.length_m, b.width_m, b.height_m), "body")]
            )
        ]
        for side in SIDES:
            arm = self._arms[side]
            f = f"arm_{side}"
            for n, length in enumerate(arm.link_lengths_m, start=1):
                cyl = {
                    "pose": _pose((0.0, 0.0, -length / 2)),
                    "size": _v((LINK_DIAMETER_M, LINK_DIAMETER_M, length)),
                    "bottom_scale": 1.0,
                    "top_scale": 1.0,
                    "color": _color("link"),
                }
                out.append(_entity(ts, f"{f}/link{n}", f"{f}/link{n}", True, cylinders=[cyl]))
            d = 2 * arm.end_effector_radius_m
            out.append(_entity(ts, f"{f}/ee", f"{f}/ee", True, spheres=[_sphere((0, 0, 0), d, side)]))
        return out

    def _contact(self, t: float, msg: ContactMsg) -> Json:
        assert msg.arm is not None and msg.point_world_m is not None
        n = len(self._contacts)
        p = msg.point_world_m
        return _entity(
            stamp(t),
            WORLD_NED,
            f"contact/{n}",
            spheres=[_sphere(p, 0.04, msg.arm)],
            texts=[_text(_up(p, 0.06), f"{msg.arm} {msg.t_s:.1f} s", msg.arm)],
        )

    def _landing_entity(self, t: float, msg: LandingMsg) -> Json:
        b = self._body
        yaw = math.radians(msg.yaw_deg)
        q = _q(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))  # level body, heading yaw (NED z is down)
        arrow = {
            "pose": _pose(msg.touchdown_ned_m, q),
            "shaft_length": 0.3,
            "shaft_diameter": 0.02,
            "head_length": 0.08,
            "head_diameter": 0.05,
            "color": _color("landing"),
        }
        return _entity(
            stamp(t),
            WORLD_NED,
            "landing/planned",
            cubes=[_cube(msg.touchdown_ned_m, (b.length_m, b.width_m, b.height_m), "landing", q)],
            arrows=[arrow],
            texts=[_text(_up(msg.touchdown_ned_m, 0.2), f"landing {msg.incline_deg:.1f} deg", "landing")],
        )


def _patch(
    t: float, ident: str, point: Sequence[float], normal: Sequence[float], side_m: float, color: str
) -> Json:
    """A thin translucent square of a plane, centred on `point`, in world_ned."""
    cube = _cube(point, (side_m, side_m, 0.004), color, z_onto(normal))
    return _entity(stamp(t), WORLD_NED, ident, cubes=[cube])


def _update(entities: list[Json]) -> Json:
    return {"deletions": [], "entities": list(entities)}


def _up(p: Sequence[float], by_m: float) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]) - by_m)


def _wxyz_to_xyzw(q: Sequence[float]) -> Json:
    return _q(float(q[1]), float(q[2]), float(q[3]), float(q[0]))


def _axis_q(axis: int, angle_rad: float) -> Json:
    s, c = math.sin(angle_rad / 2), math.cos(angle_rad / 2)
    return _q(s, 0.0, 0.0, c) if axis == 0 else _q(0.0, s, 0.0, c)
