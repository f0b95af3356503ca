"""The Foxglove 3-D scene in the flight log: the frame tree against the arm model, and a SITL run's MCAP."""

from __future__ import annotations

import importlib.util
import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from uamflight.config import ARM_SIDES as SIDES
from uamflight.config import VehicleConfig
from uamflight.model.arm import forward_kinematics
from uamflight.model.frames import euler_to_quat, quat_to_matrix
from uamflight.telemetry.foxglove_schemas import SCHEMAS
from uamflight.telemetry.scene import SCENE_TOPICS, WORLD, SceneBuilder, z_onto

Tf = dict[str, Any]


def _matrix(q: dict[str, float]) -> np.ndarray:
    return quat_to_matrix((q["w"], q["x"], q["y"], q["z"]))


def _chain(tfs: list[Tf], child: str, root: str = WORLD) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of `child` in `root`, composed parent by parent; raises KeyError on a broken chain."""
    by_child = {tf["child_frame_id"]: tf for tf in tfs}
    R, p = np.eye(3), np.zeros(3)
    frame = child
    while frame != root:
        tf = by_child[frame]
        Rp, tp = _matrix(tf["rotation"]), np.array([tf["translation"][k] for k in "xyz"])
        R, p = Rp @ R, Rp @ p + tp
        frame = tf["parent_frame_id"]
    return R, p


def test_the_frame_tree_puts_each_end_effector_where_the_arm_model_does(vehicle: VehicleConfig) -> None:
    rng = np.random.default_rng(3)
    pos = (1.5, -0.4, -2.0)
    q_wxyz = euler_to_quat(0.1, -0.2, 0.7)
    R_wb = quat_to_matrix(q_wxyz)
    ned_to_enu = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    for _ in range(20):
        builder = SceneBuilder(vehicle)
        joints = {side: tuple(rng.uniform(-1.2, 1.2, 3)) for side in SIDES}
        builder._joints = joints  # type: ignore[assignment]
        tfs = builder.transforms(12.5, pos, q_wxyz)["transforms"]
        assert {tf["timestamp"]["sec"] for tf in tfs} == {12} and {tf["timestamp"]["nsec"] for tf in tfs} == {
            500_000_000
        }
        for side in SIDES:
            _, p_ee = _chain(tfs, f"arm_{side}/ee")
            ee_body = forward_kinematics(joints[side], vehicle.arms[side])
            want_ned = np.array(pos) + R_wb @ ee_body
            np.testing.assert_allclose(p_ee, ned_to_enu @ want_ned, atol=1e-9)
        R_body, _ = _chain(tfs, "body")
        np.testing.assert_allclose(R_body @ np.array([1.0, 0, 0]), ned_to_enu @ R_wb[:, 0], atol=1e-12)


@pytest.mark.parametrize("n", [(0.0, 0.0, -1.0), (0.3, -0.2, -0.93), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)])
def test_z_onto_turns_the_patch_normal_onto_the_plane_normal(n: tuple[float, float, float]) -> None:
    v = np.array(n) / np.linalg.norm(n)
    z = _matrix(z_onto(tuple(v))) @ np.array([0.0, 0.0, 1.0])
    assert abs(abs(float(z @ v)) - 1.0) < 1e-12


def _read(path: Path) -> dict[str, list[tuple[int, dict[str, Any]]]]:
    out: dict[str, list[tuple[int, dict[str, Any]]]] = defaultdict(list)
    with open(path, "rb") as f:
        reader = make_reader(f)
        schemas = {s.id: s for s in reader.get_summary().schemas.values()}  # type: ignore[union-attr]
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.topic in SCENE_TOPICS:
                assert schema is not None and schema.name == SCENE_TOPICS[channel.topic]
                assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
                assert json.loads(schemas[schema.id].data)["title"] == schema.name
            out[channel.topic].append((message.log_time, json.loads(message.data)))
    return out


def _ns(stamp: dict[str, int]) -> int:
    return stamp["sec"] * 1_000_000_000 + stamp["nsec"]


@pytest.mark.sitl
@pytest.mark.slow
def test_a_sitl_flight_log_holds_the_whole_scene(tmp_path: Path) -> None:
    from uamflight_sim.inprocess.run import RunOptions, run_sim

    path = tmp_path / "flight.mcap"
    report = run_sim(slope_deg=20.6, seed=3, options=RunOptions(mcap_path=path))
    assert report.summary["outcome"] == "landed", report.summary
    log = _read(path)
    assert set(SCHEMAS) == set(SCENE_TOPICS.values())

    # /tf: the whole tree, every tick, at the flight's own time (the state's), 20 Hz of it.
    tf = log["/tf"]
    state_ns = {t for t, _ in log["state"]}
    sim_s = report.summary["sim_time_s"]
    assert len(tf) >= 0.9 * 20 * sim_s, (len(tf), sim_s)
    last = -1
    for t_ns, msg in tf:
        assert t_ns in state_ns and t_ns > last
        last = t_ns
        tfs = msg["transforms"]
        assert {_ns(x["timestamp"]) for x in tfs} == {t_ns}
        for side in SIDES:
            _chain(tfs, f"arm_{side}/ee")  # complete from world to the end-effector

    # The scene: every topic ordered in time and at the flight's times, the entities present.
    for topic in SCENE_TOPICS:
        times = [t for t, _ in log[topic]]
        assert times, topic
        assert times == sorted(times) and times[-1] <= round(sim_s * 1e9) + 1, topic
    contacts = log["/scene/contacts"][-1][1]["entities"]
    assert len(contacts) == len(report.summary["contacts"])
    labels = sorted(e["texts"][0]["text"] for e in contacts)
    assert labels == sorted(f"{c['arm']} {c['t_s']:.1f} s" for c in report.summary["contacts"])
    for e, c in zip(contacts, report.summary["contacts"], strict=True):
        p = e["spheres"][0]["pose"]["position"]
        np.testing.assert_allclose([p["x"], p["y"], p["z"]], c["point_world_m"], atol=1e-9)
    plane = log["/scene/plane"][-1][1]["entities"][0]
    assert f"{report.summary['estimated_incline_deg']:.1f} deg" in plane["texts"][0]["text"]
    roof = log["/scene/roof_true"][-1][1]["entities"][0]
    q = roof["cubes"][0]["pose"]["orientation"]
    tilt = math.degrees(math.acos(abs(float(_matrix(q)[2, 2]))))
    assert abs(tilt - report.summary["true_incline_deg"]) < 1e-6
    assert log["/scene/landing"] and log["/scene/vehicle"][0][1]["entities"]
    if importlib.util.find_spec("matplotlib") is not None:  # the still of the same scene draws
        from uamflight.scene_figure import scene_figure

        png = scene_figure(path, tmp_path / "scene.png")
        assert png.stat().st_size > 20_000
    path_entity = log["/scene/path"][-1][1]["entities"][0]
    assert path_entity["frame_id"] == "world_ned" and len(path_entity["lines"][0]["points"]) >= 4.5 * sim_s


LAYOUT = Path(__file__).parents[2] / "deploy" / "foxglove" / "uamflight.json"


def _field_exists(model: type, path: str) -> bool:
    """`right.q_rad[0]` on a pydantic model: every name a field, indices on tuples only."""
    import typing

    import pydantic

    tp: Any = model
    for part in path.split("."):
        name, _, index = part.partition("[")
        if not (isinstance(tp, type) and issubclass(tp, pydantic.BaseModel)) or name not in tp.model_fields:
            return False
        tp = tp.model_fields[name].annotation
        if index:
            args = typing.get_args(tp)
            if typing.get_origin(tp) is not tuple or not args:
                return False
            tp = args[0]
    return True


def test_the_shipped_layout_names_only_topics_frames_and_fields_the_log_has(vehicle: VehicleConfig) -> None:
    from uamflight.telemetry.messages import TOPICS

    layout = json.loads(LAYOUT.read_text())
    configs = layout["configById"]
    placed = json.dumps(layout["layout"])
    assert all(panel_id in placed for panel_id in configs), "a configured panel is not in the layout tree"
    three_d = configs["3D!uamflight"]
    assert three_d["followTf"] == WORLD and three_d["layers"]["grid"]["frameId"] == WORLD
    assert set(three_d["topics"]) <= set(SCENE_TOPICS)
    frames = {
        tf["child_frame_id"]
        for tf in SceneBuilder(vehicle).transforms(0.0, (0, 0, 0), (1, 0, 0, 0))["transforms"]
    }
    assert {k.removeprefix("frame:") for k in three_d["transforms"]} <= frames
    paths = [p["value"] for cfg in configs.values() for p in cfg.get("paths", [])]
    assert len(paths) >= 10
    for value in paths:
        topic, _, field_path = value.partition(".")
        assert topic in TOPICS and _field_exists(TOPICS[topic], field_path), value


def test_a_new_flight_starts_the_scene_over(vehicle: VehicleConfig) -> None:
    """A live view outlives one SITL run: when the flight's time restarts, so do the scene's topics."""
    from uamflight.telemetry.messages import ContactMsg, StateMsg

    def state(t: float) -> StateMsg:
        return StateMsg(
            t_s=t, phase="probe", pos_ned_m=(1, 0, -1.5), vel_ned_m_s=(0, 0, 0), q_wxyz=(1, 0, 0, 0),
            armed=True, landed=False, mode="offboard", battery_v=24.8, battery_remaining=0.8,
        )  # fmt: skip

    b = SceneBuilder(vehicle)
    b.feed("state", state(100.0))
    touch = ContactMsg(
        t_s=100.0, arm="left", point_world_m=(1, 0, -1), tau_body_nm=(0.4, 0, 0), angle_deg=3.0
    )
    assert b.feed("contact", touch)[0][0] == "/scene/contacts"
    out = b.feed("state", state(0.01))
    tf = [m for topic, t, m in out if topic == "/tf"]
    assert tf and tf[0]["transforms"][0]["timestamp"] == {"sec": 0, "nsec": 10_000_000}
    assert not [
        topic for topic, _, _ in out if topic == "/scene/contacts"
    ]  # the old flight's contact is gone


def test_the_scene_still_needs_a_log_with_a_scene(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from uamflight.scene_figure import SceneLogError, scene_figure
    from uamflight.telemetry.log import FlightLog

    with FlightLog(tmp_path / "old.mcap") as log:  # a log without the scene (written before it existed)
        log.write_gyro(1.0, (0.0, 0.0, 0.0))
    with pytest.raises(SceneLogError, match="no 3-D scene"):
        scene_figure(tmp_path / "old.mcap", tmp_path / "x.png")
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file")
    with pytest.raises(SceneLogError, match="not a readable flight log"):
        scene_figure(tmp_path / "junk.mcap", tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()
