"""Recorded pipeline inputs for `uamflight replay`: from our MCAP flight log or from a PX4 ULog.

Everything is resampled onto the gyro samples, the observer's clock: motor commands, arm states and the
pose are held from their latest sample at or before each gyro sample (zero commands before the first motor
sample: the vehicle is on the ground). Times are seconds from the start of the log.

PX4 ULog:
- gyro: `sensor_combined.gyro_rad[0..2]`, its `timestamp` [us] being the gyro sample time;
- motors: `actuator_motors.control[0..n-1]` (normalized 0..1), in PX4's rotor order, which is checked
  against the vehicle config with the log's `CA_ROTOR{i}_PX/PY/KM` (sign of the hub position and of the
  drag torque, KM > 0 = ccw);
- or, with `input="torque"`, `vehicle_torque_setpoint.xyz` (normalized, ~50 Hz) times a per-axis scale
  [N m per unit] plus `vehicle_thrust_setpoint.xyz[2]` (normalized collective: minus the mean motor
  command), turned into equivalent motor commands through the vehicle's allocation (the Fz and moment
  rows). PX4's normalized torque has no physical unit; the scale comes from the user or, with "auto",
  from a least-squares fit of the vehicle-model moments of `actuator_motors` against the setpoint in the
  same log (for the real log: about 9.6 / 10.1 / 3.2 N m).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from uamflight.config.vehicle import VehicleConfig
from uamflight.errors import UamError
from uamflight.model.frames import FloatArray
from uamflight.model.rotors import allocation_matrix
from uamflight.telemetry.log import read_log

InputKind = Literal["motors", "torque"]


class ReplayError(UamError):
    """A log cannot be replayed (unreadable, missing topics, rotor order differs from the config)."""


@dataclass
class ReplayInputs:
    source: str  # "mcap" | "ulog"
    input_kind: str
    t_s: FloatArray  # (n,) gyro sample times from the log start
    omega_rad_s: FloatArray  # (n, 3)
    u: FloatArray  # (n, m) held motor commands
    arms: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None  # held q/qdot right, left
    pos_ned_m: FloatArray | None = None  # (n, 3) held
    q_wxyz: FloatArray | None = None  # (n, 4) held
    torque_scale_nm: tuple[float, float, float] | None = None
    rotor_order_checked: bool = False
    truncated: bool = False


def _held(t_src: FloatArray, values: FloatArray, t: FloatArray, before: FloatArray | None) -> FloatArray:
    """values (k, d) at times t_src, held onto t; `before` (d,) before the first sample (None: back-fill)."""
    idx = np.searchsorted(t_src, t, side="right") - 1
    out = values[np.maximum(idx, 0)].astype(float)
    if before is not None:
        out[idx < 0] = before
    return out


# --- PX4 ULog ----------------------------------------------------------------------------------------------


def check_rotor_order(params: dict[str, Any], vehicle: VehicleConfig) -> None:
    """Raise ReplayError unless the log's CA_ROTOR geometry has our rotors in our order."""
    n = len(vehicle.rotors)
    count = params.get("CA_ROTOR_COUNT")
    if count is None:
        raise ReplayError("the log has no CA_ROTOR_COUNT parameter: cannot check the rotor order")
    if int(count) != n:
        raise ReplayError(f"the log has {int(count)} rotors, the vehicle config {n}")
    problems = []
    for i, r in enumerate(vehicle.rotors):
        px, py, km = (float(params.get(f"CA_ROTOR{i}_{k}", 0.0)) for k in ("PX", "PY", "KM"))
        cx, cy, _ = r.position_body_m
        spin = "ccw" if km > 0 else "cw"
        if np.sign(px) != np.sign(cx) or np.sign(py) != np.sign(cy) or spin != r.spin:
            problems.append(
                f"rotor {i}: log ({px:+.3f}, {py:+.3f}, {spin}) vs config ({cx:+.3f}, {cy:+.3f}, {r.spin})"
            )
    if problems:
        raise ReplayError("rotor order of the log differs from the vehicle config: " + "; ".join(problems))


def _ulog_topic(ulog: Any, name: str) -> dict[str, FloatArray]:
    try:
        return dict(ulog.get_dataset(name).data)
    except (KeyError, IndexError, ValueError) as exc:
        raise ReplayError(f"the ULog has no '{name}' topic") from exc


def load_ulog(
    path: str | Path,
    vehicle: VehicleConfig,
    input_kind: InputKind = "motors",
    torque_scale_nm: tuple[float, float, float] | Literal["auto"] | None = None,
) -> ReplayInputs:
    from pyulog import ULog  # heavy-ish; only replay needs it

    try:
        ulog = ULog(str(path))
    except Exception as exc:  # pyulog raises bare exceptions on bad files
        raise ReplayError(f"{path}: not a readable ULog: {exc}") from exc
    check_rotor_order(ulog.initial_parameters, vehicle)
    t0_us = float(ulog.start_timestamp)
    sc = _ulog_topic(ulog, "sensor_combined")
    t = (sc["timestamp"].astype(float) - t0_us) * 1e-6
    omega = np.stack([sc[f"gyro_rad[{i}]"].astype(float) for i in range(3)], axis=1)
    n_rot = len(vehicle.rotors)
    am = _ulog_topic(ulog, "actuator_motors")
    tm = (am["timestamp"].astype(float) - t0_us) * 1e-6
    U = np.stack([am[f"control[{i}]"].astype(float) for i in range(n_rot)], axis=1)
    U = np.where(np.isfinite(U), U, 0.0)  # PX4 writes NaN for a disarmed motor
    if input_kind == "motors":
        u = _held(tm, U, t, np.zeros(n_rot))
        return ReplayInputs("ulog", "motors", t, omega, u, rotor_order_checked=True)
    if torque_scale_nm is None:
        raise ReplayError(
            "--input torque needs --torque-scale-nm (three numbers or 'auto'), see replay --help"
        )
    ts = _ulog_topic(ulog, "vehicle_torque_setpoint")
    th = _ulog_topic(ulog, "vehicle_thrust_setpoint")
    tt = (ts["timestamp"].astype(float) - t0_us) * 1e-6
    T = np.stack([ts[f"xyz[{i}]"].astype(float) for i in range(3)], axis=1)
    N = allocation_matrix(vehicle)
    k = vehicle.thrust.thrust_per_command_n
    if torque_scale_nm == "auto":
        M = (N[3:] @ (k * U.T)).T  # model moments of the logged motor commands
        Th = _held(tt, T, tm, np.zeros(3))
        fit = [float(Th[:, i] @ M[:, i]) / max(float(Th[:, i] @ Th[:, i]), 1e-12) for i in range(3)]
        scale = (fit[0], fit[1], fit[2])
    else:
        scale = (float(torque_scale_nm[0]), float(torque_scale_nm[1]), float(torque_scale_nm[2]))
    thz = _held(
        (th["timestamp"].astype(float) - t0_us) * 1e-6, th["xyz[2]"].astype(float)[:, None], tt, np.zeros(1)
    )
    # Wanted [Fz, Mx, My, Mz] per setpoint -> rotor thrusts through the square part of the allocation.
    W = np.column_stack([thz[:, 0] * n_rot * k, T * np.asarray(scale)])
    A = N[[2, 3, 4, 5]]
    f = np.linalg.lstsq(A, W.T, rcond=None)[0]
    u = _held(tt, (f / k).T, t, np.zeros(n_rot))
    s3 = (scale[0], scale[1], scale[2])
    return ReplayInputs("ulog", "torque", t, omega, u, torque_scale_nm=s3, rotor_order_checked=True)


# --- our MCAP ----------------------------------------------------------------------------------------------


def load_mcap(path: str | Path, vehicle: VehicleConfig) -> ReplayInputs:
    contents = read_log(path)
    gyro = contents.topic("raw/gyro")
    if not gyro:
        raise ReplayError(f"{path}: no raw/gyro messages (was the flight log written with raw inputs?)")
    t_abs = np.array([m.data["t_s"] for m in gyro], dtype=float)
    t0 = float(t_abs.min())
    t = t_abs - t0
    omega = np.array([m.data["w_body_rad_s"] for m in gyro], dtype=float)
    n_rot = len(vehicle.rotors)
    motors = contents.topic("raw/motors")
    if motors:
        tm = np.array([m.data["t_s"] for m in motors], dtype=float) - t0
        U = np.array([m.data["u"] for m in motors], dtype=float)
        if U.shape[1] != n_rot:
            raise ReplayError(
                f"{path}: {U.shape[1]} motor commands per sample, the vehicle has {n_rot} rotors"
            )
        u = _held(tm, U, t, np.zeros(n_rot))
    else:
        u = np.zeros((t.size, n_rot))
    inputs = ReplayInputs("mcap", "motors", t, omega, u, truncated=contents.truncated)
    arms = contents.topic("raw/arms")
    if arms:
        ta = np.array([m.data["t_s"] for m in arms], dtype=float) - t0
        cols = [
            np.array([m.data[side][key] for m in arms], dtype=float)
            for side in ("right", "left")
            for key in ("q_rad", "qdot_rad_s")
        ]
        qr, qdr, ql, qdl = (_held(ta, c, t, None) for c in cols)
        inputs.arms = (qr, qdr, ql, qdl)
    pose = contents.topic("raw/pose")
    if pose:
        tp = np.array([m.data["t_s"] for m in pose], dtype=float) - t0
        inputs.pos_ned_m = _held(tp, np.array([m.data["pos_ned_m"] for m in pose], dtype=float), t, None)
        inputs.q_wxyz = _held(tp, np.array([m.data["q_wxyz"] for m in pose], dtype=float), t, None)
    return inputs


def load_inputs(
    path: str | Path,
    vehicle: VehicleConfig,
    input_kind: InputKind = "motors",
    torque_scale_nm: tuple[float, float, float] | Literal["auto"] | None = None,
) -> ReplayInputs:
    p = Path(path)
    if not p.is_file():
        raise ReplayError(f"{p}: no such file")
    with open(p, "rb") as f:
        magic = f.read(8)
    if magic.startswith(b"\x89MCAP"):
        if input_kind != "motors":
            raise ReplayError("--input torque is for PX4 ULogs; our MCAP logs hold the motor commands")
        return load_mcap(p, vehicle)
    if magic.startswith(b"ULog"):
        return load_ulog(p, vehicle, input_kind, torque_scale_nm)
    raise ReplayError(f"{p}: neither an MCAP nor a ULog file")
