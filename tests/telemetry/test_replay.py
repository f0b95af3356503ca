"""`uamflight replay` on the two real PX4 ULogs and on one of our MCAP logs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uamflight.cli import main
from uamflight.config import VehicleConfig
from uamflight.model.rotors import allocation_matrix
from uamflight.telemetry.log import FlightLog
from uamflight.telemetry.messages import ArmsMsg, GyroMsg, JointsMsg, MotorsMsg, PoseMsg
from uamflight.telemetry.replay_inputs import ReplayError, check_rotor_order

DATA = Path(__file__).resolve().parents[1] / "data"
REAL = DATA / "px4-real-hover-2025-08-26.ulg"
SITL = DATA / "px4-gazebo-sitl-2025-06-26.ulg"


def _replay(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:
    assert main(["replay", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_real_hover_statistics_match_the_seed_system(capsys: pytest.CaptureFixture[str]) -> None:
    r = _replay(capsys, str(REAL), "--from", "17", "--to", "44", "--set", "observer.gain_rad_s=5")
    assert r["rotor_order_checked"]
    assert 3800 <= r["samples"] <= 4000  # 27 s at ~145 Hz nominal, 133 Hz median
    assert 125 <= r["gyro_rate_hz"] <= 150
    # seed system at K = 5: mean about (-0.04, 0.04, -0.16), std 0.04 / 0.03 / 0.02 N m
    mean, std, peak = r["residual_mean_nm"], r["residual_std_nm"], r["residual_max_abs_nm"]
    assert -0.08 < mean[0] < 0.0 and 0.0 < mean[1] < 0.08 and -0.22 < mean[2] < -0.08
    assert 0.02 < std[0] < 0.06 and 0.02 < std[1] < 0.06 and 0.005 < std[2] < 0.04
    assert max(peak) < 0.3  # hover: well under the 0.4 N m threshold
    assert r["contacts"] == []


def test_gain_changes_the_noise_and_torque_input_works(capsys: pytest.CaptureFixture[str]) -> None:
    k5 = _replay(capsys, str(REAL), "--from", "17", "--to", "44", "--set", "observer.gain_rad_s=5")
    k10 = _replay(capsys, str(REAL), "--from", "17", "--to", "44", "--set", "observer.gain_rad_s=10")
    assert all(b > a for a, b in zip(k5["residual_std_nm"], k10["residual_std_nm"], strict=True))
    tq = _replay(
        capsys, str(REAL), "--from", "17", "--to", "44", "--input", "torque", "--torque-scale-nm", "auto"
    )
    assert tq["input"] == "torque" and all(2.0 < s < 20.0 for s in tq["torque_scale_nm"])
    assert abs(tq["residual_mean_nm"][2] - k10["residual_mean_nm"][2]) < 0.05


def test_sitl_log_replays(capsys: pytest.CaptureFixture[str]) -> None:
    r = _replay(capsys, str(SITL))
    assert r["rotor_order_checked"] and r["samples"] == 2754
    assert 245 <= r["gyro_rate_hz"] <= 255
    # Gazebo's gyro is nearly noise-free and the model symmetric: the residual stays tiny
    assert max(r["residual_max_abs_nm"]) < 0.05 and r["contacts"] == []


@pytest.mark.parametrize(
    ("item", "needle"),
    [
        ("observer.gain=5", "unknown key 'observer.gain'"),
        ("observer.gain_rad_s=-5", "observer.gain_rad_s"),
        ("detector.threshold_nm=lots", "detector.threshold_nm"),
        ("nonsense", "expected key=value"),
    ],
)
def test_bad_set_is_exit_2_with_a_clear_message(
    capsys: pytest.CaptureFixture[str], item: str, needle: str
) -> None:
    assert main(["replay", str(REAL), "--set", item, "--json"]) == 2
    err = capsys.readouterr().err
    assert needle in err and "--set" in err


def test_rotor_order_mismatch_is_refused(vehicle: VehicleConfig) -> None:
    params = {"CA_ROTOR_COUNT": 4}
    for i, r in enumerate(vehicle.rotors):
        params |= {
            f"CA_ROTOR{i}_PX": r.position_body_m[0],
            f"CA_ROTOR{i}_PY": r.position_body_m[1],
            f"CA_ROTOR{i}_KM": 0.05 if r.spin == "ccw" else -0.05,
        }
    check_rotor_order(params, vehicle)
    params["CA_ROTOR1_KM"], params["CA_ROTOR2_KM"] = -0.05, 0.05
    with pytest.raises(ReplayError, match="rotor 1"):
        check_rotor_order(params, vehicle)


def _synthetic_log(path: Path, vehicle: VehicleConfig) -> None:
    """Hover with zero body rates; from 3.0 to 3.5 s the motors make -0.6 N m of roll that the body does not
    feel, i.e. an external +0.6 N m holds it (a contact)."""
    N = allocation_matrix(vehicle)
    k = vehicle.thrust.thrust_per_command_n
    hover = np.full(4, 0.5)
    A = N[[2, 3, 4, 5]]
    f_push = np.linalg.solve(A, A @ (k * hover) + np.array([0.0, -0.6, 0.0, 0.0]))
    push = f_push / k
    q = {"right": (1.047, 0.0, 1.6), "left": (-1.047, 0.0, -1.6)}
    joints = _still_joints(q)
    with FlightLog(path) as log:
        for i in range(1500):
            t = 10.0 + i * 0.004
            u = push if 13.0 <= t < 13.5 else hover
            if i % 5 == 0:
                log.write("raw/motors", MotorsMsg(t_s=t, u=tuple(float(v) for v in u)))
                log.write("raw/arms", ArmsMsg(t_s=t, right=joints["right"], left=joints["left"]))
                log.write(
                    "raw/pose",
                    PoseMsg(t_s=t, pos_ned_m=(1, 0, -1), vel_ned_m_s=(0, 0, 0), q_wxyz=(1, 0, 0, 0)),
                )
            log.write("raw/gyro", GyroMsg(t_s=t, w_body_rad_s=(0.0, 0.0, 0.0)))


def test_mcap_replay_finds_the_contact_and_a_higher_threshold_does_not(
    tmp_path: Path, vehicle: VehicleConfig, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "flight.mcap"
    _synthetic_log(path, vehicle)
    r = _replay(capsys, str(path), "--from", "1", "--to", "5.9")
    assert r["source"] == "mcap" and r["samples"] > 1200 and abs(r["gyro_rate_hz"] - 250) < 1
    assert len(r["contacts"]) == 1
    c = r["contacts"][0]
    assert 3.0 < c["onset_t_s"] < 3.2 and c["tau_nm"][0] > 0.4  # times from the log start
    assert r["residual_max_abs_nm"][0] > 0.55
    r = _replay(capsys, str(path), "--from", "1", "--to", "5.9", "--set", "detector.threshold_nm=0.8")
    assert r["contacts"] == []


def _touch_log(path: Path, vehicle: VehicleConfig, q_wxyz: tuple[float, float, float, float]) -> None:
    """Still arms, a pitched hover pose; an external torque p_e x f of the right arm (3.0-3.5 s) then of
    the left arm (5.0-5.5 s), f the roof pushing back along minus each arm's probing direction (the
    flight's, mirrored for the left arm): what `localize` takes as the force of a still end-effector."""
    from uamflight.config import load_mission
    from uamflight.model.arm import forward_kinematics
    from uamflight.model.pipeline import probe_direction

    probing = load_mission().probing
    N = allocation_matrix(vehicle)
    k = vehicle.thrust.thrust_per_command_n
    hover = np.full(4, 0.5)
    A = N[[2, 3, 4, 5]]
    # q2 swings the arms forward: the end-effectors off the y-z plane, so the mirror shows in the moment.
    q = {"right": (1.047, 0.4, 1.6), "left": (-1.047, 0.4, -1.6)}
    push = {}
    for s, q_s in q.items():
        tau = np.cross(forward_kinematics(q_s, vehicle.arms[s]), -np.asarray(probe_direction(probing, s)))
        tau *= 0.6 / np.linalg.norm(tau)
        push[s] = np.linalg.solve(A, A @ (k * hover) + np.concatenate([[0.0], -tau])) / k
    js = _still_joints(q)
    with FlightLog(path) as log:
        for i in range(2000):
            t = 10.0 + i * 0.004
            u = push["right"] if 13.0 <= t < 13.5 else push["left"] if 15.0 <= t < 15.5 else hover
            if i % 5 == 0:
                log.write("raw/motors", MotorsMsg(t_s=t, u=tuple(float(v) for v in u)))
                log.write("raw/arms", ArmsMsg(t_s=t, right=js["right"], left=js["left"]))
                log.write(
                    "raw/pose", PoseMsg(t_s=t, pos_ned_m=(1, 0, -1), vel_ned_m_s=(0, 0, 0), q_wxyz=q_wxyz)
                )
            log.write("raw/gyro", GyroMsg(t_s=t, w_body_rad_s=(0.0, 0.0, 0.0)))


def test_mcap_replay_localizes_as_the_flight_left_arm_mirrored_and_the_horizontal_body_x_axis(
    tmp_path: Path, vehicle: VehicleConfig, capsys: pytest.CaptureFixture[str]
) -> None:
    """The replay localizes with the flight's probing directions (the left arm's mirrored) and fits the
    two-point plane with the horizontal body x axis: a vehicle pitched 10 deg does not tilt the roof."""
    import math

    pitch = math.radians(10.0)
    q_wxyz = (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)
    path = tmp_path / "flight.mcap"
    _touch_log(path, vehicle, q_wxyz)
    r = _replay(capsys, str(path), "--from", "1", "--to", "7.9", "--set", "landing.min_contacts=2")
    assert [c["arm"] for c in r["contacts"]] == ["right", "left"], r["contacts"]
    assert all(c["angle_deg"] < 1.0 for c in r["contacts"])  # the torque is the virtual moment itself
    n = r["surface"]["normal_ned"]
    assert abs(n[0]) < 1e-4  # the plane holds the horizontal body x axis (north), not the pitched one


def _still_joints(q: dict[str, tuple[float, float, float]]) -> dict[str, JointsMsg]:
    """Each arm held still at its joint angles, as the flight log records it."""
    return {
        s: JointsMsg(
            q_rad=q_s,
            qdot_rad_s=(0, 0, 0),
            current_a=(0, 0, 0),
            temperature_c=(30, 30, 30),
            fault_flags=(0, 0, 0),
        )
        for s, q_s in q.items()
    }
