"""`uamflight replay LOG [--from S] [--to S] [--set key=value ...] [--json]`: the observer and the contact
detector on a recorded flight (our MCAP or a PX4 ULog), with changed parameters."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from uamflight.config import CONFIG_DIR
from uamflight.errors import ConfigError


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "replay",
        help="re-run observer + detection on a flight log (MCAP or PX4 ULog) with changed parameters",
        description=(
            "Times are seconds from the log start. Statistics are of the raw residual over the window; "
            "detection subtracts the bias averaged over the window's first "
            "observer.bias_calibration.window_s. "
            "ULog: gyro from sensor_combined, motors from actuator_motors (rotor order checked against "
            "CA_ROTOR*), or --input torque: vehicle_torque_setpoint x --torque-scale-nm."
        ),
    )
    p.add_argument("log", type=Path, help="flight log: uamflight MCAP or PX4 .ulg")
    p.add_argument("--from", dest="t_from", type=float, default=None, metavar="S", help="window start [s]")
    p.add_argument("--to", dest="t_to", type=float, default=None, metavar="S", help="window end [s]")
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a mission parameter (observer.gain_rad_s=5, detector.threshold_nm=0.3) or, with a "
        "vehicle. prefix, a vehicle one (vehicle.thrust.thrust_per_command_n=19.5); repeatable",
    )
    p.add_argument("--mission", type=Path, default=CONFIG_DIR / "mission.yaml", help="mission config")
    p.add_argument("--vehicle", type=Path, default=CONFIG_DIR / "vehicle.yaml", help="vehicle config")
    p.add_argument("--input", choices=("motors", "torque"), default="motors", help="ULog torque source")
    p.add_argument(
        "--torque-scale-nm",
        nargs="+",
        default=None,
        metavar="X",
        help="N m per unit of PX4's normalized torque setpoint: three numbers (x y z) or 'auto' (fit to "
        "actuator_motors of the same log)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def _scale(values: list[str] | None) -> tuple[float, float, float] | str | None:
    if values is None:
        return None
    if values == ["auto"]:
        return "auto"
    try:
        nums = [float(v) for v in values]
    except ValueError:
        nums = []
    if len(nums) != 3 or not all(v > 0 for v in nums):
        raise ConfigError(["uamflight replay: --torque-scale-nm takes three positive numbers or 'auto'"])
    return (nums[0], nums[1], nums[2])


def run(args: argparse.Namespace) -> int:
    import math

    for flag, v in (("--from", args.t_from), ("--to", args.t_to)):
        if v is not None and not math.isfinite(v):
            raise ConfigError([f"uamflight replay: {flag} must be a finite time [s], got {v}"])
    from uamflight.config import load_mission, load_vehicle
    from uamflight.telemetry.replay import apply_overrides, run_replay
    from uamflight.telemetry.replay_inputs import load_inputs

    mission, vehicle = apply_overrides(load_mission(args.mission), load_vehicle(args.vehicle), args.sets)
    scale = _scale(args.torque_scale_nm)
    inputs = load_inputs(args.log, vehicle, args.input, scale)  # type: ignore[arg-type]
    report = run_replay(inputs, vehicle, mission, args.t_from, args.t_to)
    if inputs.source == "mcap" and args.t_from is None and args.t_to is None:
        from uamflight.telemetry.replay_exact import has_detector_markers, replay_exact

        if has_detector_markers(args.log):
            # Our own log: also re-fly the pipeline exactly as armed and calibrated in flight.
            report["as_flown"] = replay_exact(args.log, vehicle, mission)
    if args.json:
        print(json.dumps(report))
        return 0
    lo, hi = report["window_s"]
    print(
        f"{args.log} ({report['source']}, {report['input']}): {report['samples']} gyro samples in "
        f"{lo}-{hi} s at {report['gyro_rate_hz']} Hz; K {report['observer_gain_rad_s']} rad/s"
    )
    for name in ("residual_mean_nm", "residual_std_nm", "residual_max_abs_nm"):
        x, y, z = report[name]
        print(f"  {name:<20} x {x:+.4f}  y {y:+.4f}  z {z:+.4f}")
    print(
        f"  contacts at {report['threshold_nm']} N m on {'/'.join(report['detector_axes'])}: "
        f"{len(report['contacts'])}"
    )
    for c in report["contacts"]:
        print(f"    t {c['t_s']:.3f} s  tau {c['tau_nm']}  arm {c['arm']}  point {c['point_world_m']}")
    if report["surface"] is not None:
        print(f"  surface: {report['surface']}")
    flown = report.get("as_flown")
    if flown is not None:
        print(
            f"  as flown (detector armed and bias calibrated as in flight): {len(flown['contacts'])} contacts"
        )
        for c in flown["contacts"]:
            p = ", ".join(f"{v:+.3f}" for v in c["point_world_m"])
            print(f"    {c['arm']:<5} t {c['t_s']:.3f} s at ({p}) m NED")
        if flown["surface"] is not None:
            sf = flown["surface"]
            print(
                f"    plane: incline {sf['incline_deg']:.3f} deg, "
                f"downhill heading {sf['heading_deg']:.2f} deg"
            )
    return 0
