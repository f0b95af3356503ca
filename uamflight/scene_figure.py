"""A still of the flight log's 3-D scene (matplotlib, extra `plot`; never imported on the drone).

It draws what Foxglove's 3-D panel shows from the very messages the panel reads (`/tf`, `/scene/*`, see
uamflight.telemetry.scene), in the panel's z-up `world` frame: the vehicle and its arms at one instant
(the last contact unless told), the flight path, the contacts, the estimated plane and (SITL) the true roof.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import NonSeekingReader

from uamflight.config import ARM_SIDES as SIDES
from uamflight.model.frames import quat_to_matrix
from uamflight.plots import pyplot
from uamflight.telemetry.scene import SCENE_TOPICS, WORLD, WORLD_NED

Json = dict[str, Any]


class SceneLogError(ValueError):
    """The file holds no 3-D scene (not a flight log, or one written before the scene existed)."""


@dataclass
class SceneLog:
    tf: list[tuple[float, list[Json]]] = field(default_factory=list)  # (t_s, transforms)
    latest: dict[str, Json] = field(default_factory=dict)  # topic -> its last message


def read_scene(path: str | Path) -> SceneLog:
    out = SceneLog()
    with open(path, "rb") as f:
        try:
            for _schema, channel, message in NonSeekingReader(f).iter_messages(
                topics=list(SCENE_TOPICS), log_time_order=False
            ):
                data = json.loads(message.data)
                if channel.topic == "/tf":
                    out.tf.append((message.log_time * 1e-9, data["transforms"]))
                else:
                    out.latest[channel.topic] = data
        except Exception as exc:
            if not out.tf:  # a log cut by a crash still draws up to its last record
                raise SceneLogError(f"{path}: not a readable flight log: {exc}") from exc
    if not out.tf:
        raise SceneLogError(f"{path}: no /tf messages: no 3-D scene in this log")
    return out


def _pose(p: Json) -> tuple[np.ndarray, np.ndarray]:
    q, t = p["orientation"], p["position"]
    return quat_to_matrix((q["w"], q["x"], q["y"], q["z"])), np.array([t["x"], t["y"], t["z"]])


def frames_in_world(transforms: list[Json]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every frame's (R, p) in `world`, composed down the tree."""
    by_child = {tf["child_frame_id"]: tf for tf in transforms}
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {WORLD: (np.eye(3), np.zeros(3))}

    def resolve(frame: str) -> tuple[np.ndarray, np.ndarray]:
        if frame not in out:
            tf = by_child[frame]
            Rp, pp = resolve(tf["parent_frame_id"])
            R, p = _pose({"orientation": tf["rotation"], "position": tf["translation"]})
            out[frame] = (Rp @ R, Rp @ p + pp)
        return out[frame]

    for child in by_child:
        resolve(child)
    return out


def _box(R: np.ndarray, c: np.ndarray, size: Json) -> np.ndarray:
    """The 8 corners of a box of `size` posed (R, c), in the same frame as c."""
    half = np.array([size["x"], size["y"], size["z"]]) / 2
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners: np.ndarray = (R @ (signs * half).T).T + c
    return corners


_EDGES = [(0, 1), (0, 2), (0, 4), (1, 3), (1, 5), (2, 3), (2, 6), (3, 7), (4, 5), (4, 6), (5, 7), (6, 7)]


def _rgba(c: Json) -> tuple[float, float, float, float]:
    return (c["r"], c["g"], c["b"], c["a"])


def scene_figure(mcap_path: str | Path, png_path: str | Path, at_s: float | None = None) -> Path:
    """Draw the scene of the log at `at_s` (default: its last contact, else its end); the PNG's path."""
    scene = read_scene(mcap_path)
    contacts = scene.latest.get("/scene/contacts", {}).get("entities", [])
    if at_s is None:
        stamps = [e["timestamp"]["sec"] + e["timestamp"]["nsec"] * 1e-9 for e in contacts]
        at_s = max(stamps) if stamps else scene.tf[-1][0]
    times = np.array([t for t, _ in scene.tf])
    k = int(np.clip(np.searchsorted(times, at_s), 0, len(times) - 1))
    t_shown, transforms = scene.tf[k]
    frames = frames_in_world(transforms)
    R_ned, p_ned = frames[WORLD_NED]

    def ned(p: np.ndarray) -> np.ndarray:
        out: np.ndarray = (R_ned @ np.asarray(p).T).T + p_ned
        return out

    plt = pyplot()
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(8.0, 6.5), dpi=120)
    ax = fig.add_subplot(projection="3d")
    pts: list[np.ndarray] = []  # what the view is framed on: the vehicle, the contacts, the estimated plane
    for topic, label in (("/scene/roof_true", "true roof"), ("/scene/plane", "estimated plane")):
        for e in scene.latest.get(topic, {}).get("entities", []):
            for cube in e.get("cubes", []):
                R, c = _pose(cube["pose"])
                quad = ned(_box(R, c, cube["size"])[[0, 2, 6, 4]])
                ax.add_collection3d(Poly3DCollection([quad], color=_rgba(cube["color"]), label=label))
                if topic == "/scene/plane":
                    pts.append(quad)
    path = [
        p for e in scene.latest.get("/scene/path", {}).get("entities", []) for p in e["lines"][0]["points"]
    ]
    if path:
        xyz = ned(np.array([[p[k] for k in "xyz"] for p in path]))
        ax.plot(*xyz.T, color="0.35", lw=1.0, label="flight path")
    for e in contacts:
        sphere = e["spheres"][0]
        p = ned(np.array([[sphere["pose"]["position"][k] for k in "xyz"]]))[0]
        ax.scatter(*p, color=_rgba(sphere["color"])[:3], s=40, depthshade=False)
        ax.text(*(p + np.array([0.0, 0.0, 0.05])), e["texts"][0]["text"], fontsize=7)
        pts.append(p[None, :])
    for e in scene.latest.get("/scene/landing", {}).get("entities", []):
        R, c = _pose(e["cubes"][0]["pose"])
        box = ned(_box(R, c, e["cubes"][0]["size"]))
        for i, j in _EDGES:
            ax.plot(*box[[i, j]].T, color="goldenrod", lw=0.9, ls="--")
    # The vehicle at t_shown: the body box and each arm's chain, posed by /tf.
    body = next(
        (e for e in scene.latest.get("/scene/vehicle", {}).get("entities", []) if e["id"] == "body"), None
    )
    if body is not None:
        Rb, pb = frames["body"]
        box = _box(Rb, pb, body["cubes"][0]["size"])
        for n, (i, j) in enumerate(_EDGES):
            ax.plot(*box[[i, j]].T, color="black", lw=1.6, label="body" if n == 0 else None)
        pts.append(box)
    for side, colour in zip(SIDES, ("tab:red", "tab:green"), strict=True):
        chain = [f"arm_{side}/{f}" for f in ("base", "link2", "link3", "ee")]
        xyz = np.array([frames[f][1] for f in chain if f in frames])
        ax.plot(*xyz.T, color=colour, lw=2.5, marker="o", ms=3, label=f"{side} arm")
        pts.append(xyz)
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    mid, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2 + 0.15, 0.5)
    ax.set(xlim=(mid[0] - half, mid[0] + half), ylim=(mid[1] - half, mid[1] + half))
    ax.set(zlim=(mid[2] - half, mid[2] + half), xlabel="east [m]", ylabel="north [m]", zlabel="up [m]")
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=22, azim=-35)
    ax.set_title(f"flight log scene at t = {t_shown:.1f} s (world frame, z up)", fontsize=10)
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles, strict=True))
    ax.legend(uniq.values(), uniq.keys(), fontsize=7, loc="upper left")
    out = Path(png_path)
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out
