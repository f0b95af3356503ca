"""Offline replay: the observer and the contact detector (and the plane fit) on recorded inputs.

The observer runs over the whole log (so the window starts with a settled filter, not a start-up
transient); statistics and detection use [t_from, t_to] only, in seconds from the log start. Statistics are
of the raw residual (no bias removed: its mean *is* the hover bias). Detection mirrors flight: with
`observer.bias_calibration.enabled` the residual averaged over the first `window_s` of the window is
subtracted, and the detector is armed over the whole window. A contact is localized (which arm, the
world point) only when the log has arm states and the pose (our MCAP); with `landing.min_contacts`
localized points the plane is estimated as in flight (`model.registration.estimate_plane`: two
points with the horizontal body x axis, more by SVD; one end-effector radius down), and contacts are
localized with the flight's probing directions (mirrored for the left arm).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, TypeVar

import numpy as np
import yaml
from pydantic import BaseModel, ValidationError

from uamflight.config import ARM_SIDES, MissionConfig, VehicleConfig
from uamflight.config.loader import format_validation, parse_value
from uamflight.errors import ConfigError, ModelError
from uamflight.model.contact import ContactDetector, contact_point_world, localize
from uamflight.model.frames import matrix_to_euler, quat_to_matrix
from uamflight.model.observer import replay as observer_replay
from uamflight.model.pipeline import probe_direction
from uamflight.model.registration import estimate_plane
from uamflight.telemetry.replay_inputs import ReplayError, ReplayInputs

M = TypeVar("M", bound=BaseModel)
Vec3f = tuple[float, float, float]


def _vec3(a: np.ndarray) -> Vec3f:
    return (float(a[0]), float(a[1]), float(a[2]))


__all__ = ["ReplayError", "apply_overrides", "run_replay"]


def _set_path(data: Any, path: list[str], raw: str, item: str) -> None:
    node = data
    for i, key in enumerate(path):
        last = i == len(path) - 1
        if isinstance(node, dict):
            if key not in node:
                known = ", ".join(sorted(str(k) for k in node))
                where = ".".join(path[: i + 1])
                raise ConfigError([f"--set {item}: unknown key '{where}' (known here: {known})"])
            if last:
                node[key] = parse_value(raw, f"--set {item}")
            else:
                node = node[key]
        elif isinstance(node, list) and key.isdigit() and int(key) < len(node):
            if last:
                node[int(key)] = parse_value(raw, f"--set {item}")
            else:
                node = node[int(key)]
        else:
            raise ConfigError([f"--set {item}: '{'.'.join(path[: i + 1])}' is not a section or a list index"])


def _override(model: M, sets: Sequence[tuple[list[str], str, str]]) -> M:
    if not sets:
        return model
    data = model.model_dump(mode="python")
    data = yaml.safe_load(yaml.safe_dump(data))  # tuples -> lists, so list indices can be set
    for path, raw, item in sets:
        _set_path(data, path, raw, item)
    try:
        return type(model).model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation("--set", exc, {})) from exc


def apply_overrides(
    mission: MissionConfig, vehicle: VehicleConfig, items: Sequence[str]
) -> tuple[MissionConfig, VehicleConfig]:
    """`key=value` items (YAML values) onto the mission config, or the vehicle config for keys starting
    with `vehicle.`; validated like the files. Raises ConfigError (CLI exit 2) on a bad key or value."""
    to_mission: list[tuple[list[str], str, str]] = []
    to_vehicle: list[tuple[list[str], str, str]] = []
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key or any(not p for p in key.split(".")):
            raise ConfigError([f"--set {item}: expected key=value, e.g. observer.gain_rad_s=5"])
        parts = key.split(".")
        if parts[0] == "vehicle":
            to_vehicle.append((parts[1:], raw, item))
        else:
            to_mission.append((parts[1:] if parts[0] == "mission" else parts, raw, item))
    for path, _, item in to_vehicle + to_mission:
        if not path:
            raise ConfigError([f"--set {item}: name a field, not a whole config"])
    return _override(mission, to_mission), _override(vehicle, to_vehicle)


def _stats(x: np.ndarray) -> dict[str, list[float]]:
    if x.shape[0] == 0:
        nan = [math.nan] * 3
        return {"residual_mean_nm": nan, "residual_std_nm": nan, "residual_max_abs_nm": nan}
    return {
        "residual_mean_nm": [round(float(v), 5) for v in x.mean(axis=0)],
        "residual_std_nm": [round(float(v), 5) for v in x.std(axis=0)],
        "residual_max_abs_nm": [round(float(v), 5) for v in np.abs(x).max(axis=0)],
    }


def run_replay(
    inputs: ReplayInputs,
    vehicle: VehicleConfig,
    mission: MissionConfig,
    t_from_s: float | None = None,
    t_to_s: float | None = None,
) -> dict[str, Any]:
    """The report (JSON-ready): samples, gyro rate, per-axis residual statistics, contacts, plane."""
    tau = observer_replay(
        vehicle, mission.observer, inputs.t_s, inputs.omega_rad_s, inputs.u, arms=inputs.arms
    )
    t = inputs.t_s
    lo = float(t[0]) if t_from_s is None else t_from_s
    hi = float(t[-1]) if t_to_s is None else t_to_s
    if hi <= lo:
        raise ReplayError(f"empty window: --from {lo} s is not before --to {hi} s")
    win = (t >= lo) & (t <= hi)
    idx = np.flatnonzero(win)
    if idx.size < 2:
        raise ReplayError(
            f"fewer than two gyro samples in [{lo}, {hi}] s (the log spans {t[0]:.2f}-{t[-1]:.2f} s)"
        )
    tw, xw = t[idx], tau[idx]
    bias = np.zeros(3)
    cal = mission.observer.bias_calibration
    if cal.enabled:
        first = tw <= tw[0] + cal.window_s
        bias = xw[first].mean(axis=0)
    det = ContactDetector(mission.detector)
    det.arm(float(tw[0]))
    contacts: list[dict[str, Any]] = []
    points: list[Vec3f] = []
    radii: list[float] = []
    body_x: Vec3f = (1.0, 0.0, 0.0)
    body_points: list[Vec3f] = []  # the seed planner's inputs (`surface.planner_frame`)
    last_pos: Vec3f = (0.0, 0.0, 0.0)
    last_yaw = 0.0
    probing = {s: probe_direction(mission.probing, s) for s in ARM_SIDES}
    for k, i in enumerate(idx):
        r = xw[k] - bias
        ev = det.update(float(tw[k]), (float(r[0]), float(r[1]), float(r[2])))
        if ev is None:
            continue
        c: dict[str, Any] = {
            "t_s": round(ev.t_s, 4),
            "onset_t_s": round(ev.onset_t_s, 4),
            "axis": ev.axis,
            "tau_nm": [round(v, 4) for v in ev.tau_nm],
            "arm": None,
            "point_world_m": None,
            "angle_deg": None,
        }
        if inputs.arms is not None and inputs.pos_ned_m is not None and inputs.q_wxyz is not None:
            qr, qdr, ql, qdl = (_vec3(a[i]) for a in inputs.arms)
            loc = localize(
                ev.tau_nm,
                {"right": (qr, qdr), "left": (ql, qdl)},
                vehicle,
                probing,
                mission.localization,
            )
            if loc.side is not None and loc.p_e_body_m is not None:
                R = quat_to_matrix(inputs.q_wxyz[i])
                p = contact_point_world(inputs.pos_ned_m[i], R, loc.p_e_body_m)
                c.update(
                    arm=loc.side,
                    point_world_m=[round(float(v), 4) for v in p],
                    angle_deg=round(loc.angle_deg[loc.side], 2),
                )
                points.append(_vec3(p))
                radii.append(vehicle.arms[loc.side].end_effector_radius_m)
                body_x = _vec3(R[:, 0])
                body_points.append(loc.p_e_body_m)
                last_pos, last_yaw = _vec3(inputs.pos_ned_m[i]), matrix_to_euler(R)[2]
        contacts.append(c)
    report: dict[str, Any] = {
        "source": inputs.source,
        "input": inputs.input_kind,
        "window_s": [round(lo, 3), round(hi, 3)],
        "samples": int(idx.size),
        "gyro_rate_hz": round(float(1.0 / np.median(np.diff(tw))), 2),
        **_stats(xw),
        "bias_nm": [round(float(v), 5) for v in bias],
        "observer_gain_rad_s": mission.observer.gain_rad_s,
        "threshold_nm": mission.detector.threshold_nm,
        "detector_axes": list(mission.detector.axes),
        "contacts": contacts,
        "rotor_order_checked": inputs.rotor_order_checked,
        "truncated_log": inputs.truncated,
        "torque_scale_nm": list(inputs.torque_scale_nm) if inputs.torque_scale_nm else None,
        "surface": None,
    }
    if len(points) >= mission.landing.min_contacts:
        try:
            plane = estimate_plane(
                points,
                radii,
                body_x,
                frame=mission.surface.planner_frame,
                body_points_m=body_points,
                plan_pos_ned_m=last_pos,
                plan_yaw_rad=last_yaw,
            )
        except ModelError as exc:
            report["surface"] = {"error": str(exc)}
        else:
            report["surface"] = {
                "normal_ned": [round(v, 5) for v in plane.normal],
                "incline_deg": round(plane.incline_deg, 3),
                "heading_deg": round(plane.downhill_heading_deg, 2),
                "residual_m": plane.residual_rms_m,
                "n_points": plane.n_points,
            }
    return report
