"""The reason vocabulary (`uamflight/reasons.py`): its strings are an interface (`--json`, campaign
`expect:` files, docs), so every member's value is pinned here, and every reason the code raises or
assigns must be a member (checked on the source, so a new string reason fails)."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import yaml

from uamflight import errors
from uamflight.reasons import Reason
from uamflight_sim.campaign.expect import CRASH_REASONS

ROOT = Path(__file__).resolve().parents[2]

PINNED = {
    "NONE": "",
    "OPERATOR_ABORT": "operator_abort", "SHUTDOWN_SIGNAL": "shutdown_signal", "LOW_BATTERY": "low_battery",
    "NO_ROOF": "no_roof", "DEGENERATE_CONTACTS": "degenerate_contacts",
    "PROBE_START_UNREACHABLE": "probe_start_unreachable", "ARM_UNREACHABLE": "arm_unreachable",
    "RAISE_ARM_FAILED": "raise_arm_failed", "NOT_ON_GROUND": "not_on_ground", "SERVO_LOST": "servo_lost",
    "BAD_SETPOINT": "bad_setpoint", "NO_SETPOINT": "no_setpoint",
    "TOO_FEW_CONTACTS": "too_few_contacts", "RESIDUAL_TOO_HIGH": "residual_too_high",
    "INCLINE_TOO_STEEP": "incline_too_steep", "UNREACHABLE": "unreachable",
    "PLANE_UNCERTAIN": "plane_uncertain",
    "PREFLIGHT_TIMEOUT": "preflight_timeout", "TAKEOFF_TIMEOUT": "takeoff_timeout",
    "APPROACH_TIMEOUT": "approach_timeout", "PROBE_TIMEOUT": "probe_timeout", "PLAN_TIMEOUT": "plan_timeout",
    "CONFIRM_TIMEOUT": "confirm_timeout", "ALIGN_TIMEOUT": "align_timeout",
    "SET_ARMS_TIMEOUT": "set_arms_timeout", "LAND_TIMEOUT": "land_timeout",
    "LINK_ERROR": "link_error", "FLIGHT_ERROR": "flight_error", "ARMS_ERROR": "arms_error",
    "JOINT_LIMIT_ERROR": "joint_limit_error", "SERVO_ERROR": "servo_error",
    "SERVO_BUS_ERROR": "servo_bus_error", "SERVO_TIMEOUT": "servo_timeout",
    "SERVO_CHECKSUM_ERROR": "servo_checksum_error", "SERVO_PROTOCOL_ERROR": "servo_protocol_error",
    "SERVO_FAULT": "servo_fault", "MODEL_ERROR": "model_error",
    "UNREACHABLE_ERROR": "unreachable_error", "DEGENERATE_GEOMETRY_ERROR": "degenerate_geometry_error",
    "LANDING_REFUSED": "landing_refused",
    "SIM_TIME_EXCEEDED": "sim_time_exceeded", "WALL_TIME_EXCEEDED": "wall_time_exceeded",
    "EXCEPTION": "exception", "WORKER_DIED": "worker_died", "WORKER_TIMEOUT": "worker_timeout",
}  # fmt: skip

# The reason of each error class the mission ends on: before the enum it was the snake-cased class name.
ERROR_REASONS = {
    "ModelError": "model_error", "UnreachableError": "unreachable_error",
    "DegenerateGeometryError": "degenerate_geometry_error", "LandingRefused": "landing_refused",
    "LinkError": "link_error", "FlightError": "flight_error", "ArmsError": "arms_error",
    "JointLimitError": "joint_limit_error", "ServoError": "servo_error", "ServoBusError": "servo_bus_error",
    "ServoTimeout": "servo_timeout", "ServoChecksumError": "servo_checksum_error",
    "ServoProtocolError": "servo_protocol_error", "ServoFault": "servo_fault", "ServoLost": "servo_lost",
}  # fmt: skip


# wirerun reports the class name of an exception that escaped the run ("FlightError"), not a reason: kept as
# it is (--json), the one reason that is a str and not a member (MissionResult.reason is `Reason | str`).
KNOWN_NON_MEMBERS: list[str] = []


def test_every_member_keeps_its_string() -> None:
    assert {r.name: r.value for r in Reason} == PINNED
    assert all(isinstance(r, str) and str(r) == r.value and f"{r}" == r.value for r in Reason)


def test_each_error_class_names_its_own_reason() -> None:
    classes = {
        name: cls
        for name, cls in inspect.getmembers(errors, inspect.isclass)
        if issubclass(cls, (errors.LinkError, errors.ModelError))
    }
    assert set(classes) == set(ERROR_REASONS)
    for name, cls in classes.items():
        assert cls.__dict__["reason"] == ERROR_REASONS[name], name  # its own, not inherited


def _sources() -> list[Path]:
    return sorted([*(ROOT / "uamflight").rglob("*.py"), *(ROOT / "sim" / "uamflight_sim").rglob("*.py")])


def _is_member(node: ast.expr) -> bool:
    return (
        isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Name)
        and node.value.id == "Reason"
        and node.attr in Reason.__members__
    )


def test_every_reason_raised_in_the_code_is_a_member() -> None:
    """`MissionAborted(r, ..)`, `LandingRefused(r, ..)`, `.abort(r, ..)`, `x.reason = r`, `error = r`: r is
    `Reason.<MEMBER>`, or passes on a reason that already is one (`exc.reason`, a variable)."""
    seen = 0
    bad: list[str] = []
    for path in _sources():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            arg: ast.expr | None = None
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
                if name in ("MissionAborted", "LandingRefused", "abort") and node.args:
                    arg = node.args[0]
            elif isinstance(node, ast.Assign):
                for tgt, val in _pairs(node):
                    if (isinstance(tgt, ast.Attribute) and tgt.attr == "reason") or (
                        isinstance(tgt, ast.Name) and tgt.id == "error"
                    ):
                        arg = val
            if arg is None or (isinstance(arg, ast.Constant) and arg.value is None):
                continue
            seen += 1
            if isinstance(arg, (ast.Constant, ast.JoinedStr)) or (
                # forwarding a scanned holder (`x.reason`, `x.error`) is fine: its own assignment is scanned
                isinstance(arg, ast.Attribute) and arg.attr not in ("reason", "error") and not _is_member(arg)
            ):
                bad.append(f"{path.relative_to(ROOT)}: {ast.unparse(arg)}")
    assert seen > 25  # the scan finds the raise sites
    assert bad == KNOWN_NON_MEMBERS, bad


def _pairs(node: ast.Assign) -> list[tuple[ast.expr, ast.expr]]:
    out: list[tuple[ast.expr, ast.expr]] = []
    for tgt in node.targets:
        if isinstance(tgt, ast.Tuple) and isinstance(node.value, ast.Tuple):
            out += list(zip(tgt.elts, node.value.elts, strict=False))
        else:
            out.append((tgt, node.value))
    return out


def test_the_reasons_of_expect_files_and_crash_summaries_are_members() -> None:
    values = {r.value for r in Reason}
    assert values >= CRASH_REASONS
    expected: set[str] = set()
    for path in (ROOT / "sim" / "scenarios").rglob("*.yaml"):
        _collect_reasons(yaml.safe_load(path.read_text()), expected)
    assert expected and expected <= values, expected - values


def _collect_reasons(doc: object, out: set[str]) -> None:
    if isinstance(doc, dict):
        for k, v in doc.items():
            if k == "reason" and isinstance(v, str):
                out.add(v)
            else:
                _collect_reasons(v, out)
    elif isinstance(doc, list):
        for v in doc:
            _collect_reasons(v, out)
