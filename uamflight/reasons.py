"""Why a mission (or a SITL run) ended other than on the roof: the machine-readable `reason` of a result.

The values are an interface: `--json` summaries, campaign `expect:` files and the docs spell them as these
strings, so a member's value never changes (tests/mission/test_reasons.py pins every one). Here, not in
`uamflight.mission`, because the pure model raises some of them (`LandingRefused`) and may not import the
mission. What the mission does on each reason (fly home, or the configured failsafe) is its policy:
`uamflight.mission.runner.GO_HOME`.
"""

from __future__ import annotations

from enum import StrEnum


class Reason(StrEnum):
    NONE = ""  # landed on the roof: no reason

    # --- the mission's own decisions (MissionAborted) ---------------------------------------------------
    OPERATOR_ABORT = "operator_abort"  # telemetry command (Mission.abort's default)
    SHUTDOWN_SIGNAL = "shutdown_signal"  # SIGTERM/SIGINT (the app's Lifecycle)
    LOW_BATTERY = "low_battery"
    NO_ROOF = "no_roof"  # no contact within the search depth
    DEGENERATE_CONTACTS = "degenerate_contacts"  # the contacts do not define a plane
    PROBE_START_UNREACHABLE = "probe_start_unreachable"
    ARM_UNREACHABLE = "arm_unreachable"  # an end-effector target while probing
    RAISE_ARM_FAILED = "raise_arm_failed"  # the arm did not clear its contact
    NOT_ON_GROUND = "not_on_ground"  # preflight: armed or in the air already
    SERVO_LOST = "servo_lost"  # a joint reports FAULT_LOST (also the ServoLost error's reason)
    BAD_SETPOINT = "bad_setpoint"  # a non-finite guidance goal
    NO_SETPOINT = "no_setpoint"  # guidance read before it had a goal

    # --- the landing planner refuses (LandingRefused, uamflight.model.landing) --------------------------
    TOO_FEW_CONTACTS = "too_few_contacts"
    RESIDUAL_TOO_HIGH = "residual_too_high"
    INCLINE_TOO_STEEP = "incline_too_steep"
    UNREACHABLE = "unreachable"  # no end-effector pose reaches the roof
    PLANE_UNCERTAIN = "plane_uncertain"  # the incline interval stayed wider than max_incline_ci95_deg

    # --- a phase ran out of its time on the mission clock (Mission._phase) -------------------------------
    PREFLIGHT_TIMEOUT = "preflight_timeout"
    TAKEOFF_TIMEOUT = "takeoff_timeout"
    APPROACH_TIMEOUT = "approach_timeout"
    PROBE_TIMEOUT = "probe_timeout"
    PLAN_TIMEOUT = "plan_timeout"
    CONFIRM_TIMEOUT = "confirm_timeout"
    ALIGN_TIMEOUT = "align_timeout"
    SET_ARMS_TIMEOUT = "set_arms_timeout"
    LAND_TIMEOUT = "land_timeout"

    # --- an error of a link or of the model reached the mission (the error class's `reason`) ------------
    LINK_ERROR = "link_error"  # e.g. the autopilot left offboard
    FLIGHT_ERROR = "flight_error"
    ARMS_ERROR = "arms_error"
    JOINT_LIMIT_ERROR = "joint_limit_error"
    SERVO_ERROR = "servo_error"
    SERVO_BUS_ERROR = "servo_bus_error"
    SERVO_TIMEOUT = "servo_timeout"
    SERVO_CHECKSUM_ERROR = "servo_checksum_error"
    SERVO_PROTOCOL_ERROR = "servo_protocol_error"
    SERVO_FAULT = "servo_fault"
    MODEL_ERROR = "model_error"
    UNREACHABLE_ERROR = "unreachable_error"
    DEGENERATE_GEOMETRY_ERROR = "degenerate_geometry_error"
    LANDING_REFUSED = "landing_refused"

    # --- the run did not end by itself (SITL, campaign workers): outcome "failed" ------------------------
    SIM_TIME_EXCEEDED = "sim_time_exceeded"  # the scenario's max sim time (simrun)
    WALL_TIME_EXCEEDED = "wall_time_exceeded"  # run_sim/run_wire's wall-time backstop
    EXCEPTION = "exception"  # the campaign worker's run raised
    WORKER_DIED = "worker_died"  # the campaign worker process died
    WORKER_TIMEOUT = "worker_timeout"  # the campaign runner killed it at its hard deadline
