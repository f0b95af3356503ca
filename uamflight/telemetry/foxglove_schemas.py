"""JSON schemas of the Foxglove well-known messages the flight log writes (`uamflight.telemetry.scene`).

Foxglove recognises a well-known message by its schema *name* (`foxglove.FrameTransforms`, ...) in any
encoding, so the log keeps JSON and needs no SDK on the drone. The schemas below list the fields we
write, in Foxglove's field names and JSON conventions (time and duration as `{"sec", "nsec"}`, enums as
integers); they are written from Foxglove's message reference, not generated from it.
"""

from __future__ import annotations

from typing import Any

Schema = dict[str, Any]


def _obj(title: str | None, props: dict[str, Schema], required: bool = True) -> Schema:
    out: Schema = {"type": "object", "properties": props}
    if title is not None:
        out["title"] = title
    if required:
        out["required"] = list(props)
    return out


def _num() -> Schema:
    return {"type": "number"}


_TIME = _obj(
    "time",
    {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
    },
)
_DURATION = _obj(
    "duration",
    {"sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}},
)
_VECTOR3 = _obj("foxglove.Vector3", {"x": _num(), "y": _num(), "z": _num()})
_QUATERNION = _obj("foxglove.Quaternion", {"x": _num(), "y": _num(), "z": _num(), "w": _num()})
_POSE = _obj("foxglove.Pose", {"position": _VECTOR3, "orientation": _QUATERNION})
_COLOR = _obj("foxglove.Color", {"r": _num(), "g": _num(), "b": _num(), "a": _num()})
_POINT3 = _obj("foxglove.Point3", {"x": _num(), "y": _num(), "z": _num()})


def _array(item: Schema) -> Schema:
    return {"type": "array", "items": item}


FRAME_TRANSFORM = _obj(
    "foxglove.FrameTransform",
    {
        "timestamp": _TIME,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _VECTOR3,
        "rotation": _QUATERNION,
    },
)
FRAME_TRANSFORMS = _obj("foxglove.FrameTransforms", {"transforms": _array(FRAME_TRANSFORM)})

_PRIMITIVES: dict[str, Schema] = {
    "cubes": _array(_obj("foxglove.CubePrimitive", {"pose": _POSE, "size": _VECTOR3, "color": _COLOR})),
    "spheres": _array(_obj("foxglove.SpherePrimitive", {"pose": _POSE, "size": _VECTOR3, "color": _COLOR})),
    "cylinders": _array(
        _obj(
            "foxglove.CylinderPrimitive",
            {"pose": _POSE, "size": _VECTOR3, "bottom_scale": _num(), "top_scale": _num(), "color": _COLOR},
        )
    ),
    "arrows": _array(
        _obj(
            "foxglove.ArrowPrimitive",
            {
                "pose": _POSE,
                "shaft_length": _num(),
                "shaft_diameter": _num(),
                "head_length": _num(),
                "head_diameter": _num(),
                "color": _COLOR,
            },
        )
    ),
    "texts": _array(
        _obj(
            "foxglove.TextPrimitive",
            {
                "pose": _POSE,
                "billboard": {"type": "boolean"},
                "font_size": _num(),
                "scale_invariant": {"type": "boolean"},
                "color": _COLOR,
                "text": {"type": "string"},
            },
        )
    ),
    "lines": _array(
        _obj(
            "foxglove.LinePrimitive",
            {
                "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
                "pose": _POSE,
                "thickness": _num(),
                "scale_invariant": {"type": "boolean"},
                "points": _array(_POINT3),
                "color": _COLOR,
            },
        )
    ),
}
SCENE_ENTITY = _obj(
    "foxglove.SceneEntity",
    {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": _DURATION,
        "frame_locked": {"type": "boolean"},
        **_PRIMITIVES,
    },
    required=False,
)
SCENE_ENTITY["required"] = ["timestamp", "frame_id", "id", "lifetime", "frame_locked"]
SCENE_UPDATE = _obj(
    "foxglove.SceneUpdate",
    {
        "deletions": _array(
            _obj(
                "foxglove.SceneEntityDeletion",
                {
                    "timestamp": _TIME,
                    "type": {"type": "integer", "description": "0 MATCHING_ID, 1 ALL"},
                    "id": {"type": "string"},
                },
            )
        ),
        "entities": _array(SCENE_ENTITY),
    },
)

SCHEMAS: dict[str, Schema] = {s["title"]: s for s in (FRAME_TRANSFORMS, SCENE_UPDATE)}
