"""Bad command lines for every subcommand: exit 2 (usage) or 1 with one message line, never a traceback.

In-process through `uamflight.cli.main` (fast); a few real subprocess runs at the end check the same from
the outside. Every case is built so that it must fail before anything is flown, opened or plotted: bad
values come with a missing file or port, so even a value the command wrongly accepted ends in a clean
failure rather than a flight. That missing file fails on its own (`sim`, `workspace`, `monitor` and
`campaign` exit 2 with "cannot read"), so neither the exit code nor a generic word shows which check
caught a bad value: every numeric case asserts the message of the option's own check, which names it.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from .conftest import assert_clean_failure, run_cli

NOFILE = "/nonexistent/uamflight-badinput"
BAD_INTS = ["abc", "", "1.5", "nan", "inf", "1e3", "0x", "--", " ", "½", "9" * 5000]
BAD_FLOATS = ["abc", "", "nan", "inf", "-inf", "NaN", "1e400", "-1e400", "9" * 400, "1,5", "0x1p3", "½"]
# What each subcommand needs besides the option under test so that nothing real happens.
SERVO_BASE = {
    "scan": ["servo", "scan", "--port", NOFILE],
    "ping": ["servo", "ping", "--port", NOFILE, "--id", "1"],
    "read": ["servo", "read", "--port", NOFILE, "--id", "1", "--reg", "Present_Position"],
    "write": ["servo", "write", "--port", NOFILE, "--id", "1", "--reg", "Goal_Position", "--value", "2048"],
    "move": ["servo", "move", "--port", NOFILE, "--id", "1", "--position", "2048"],
    "torque": ["servo", "torque", "--port", NOFILE, "--id", "1", "on"],
    "set-id": ["servo", "set-id", "--port", NOFILE, "--id", "1", "--new-id", "2", "--yes"],
    "set-baud": ["servo", "set-baud", "--port", NOFILE, "--id", "1", "--new-baud", "500000", "--yes"],
}
BASES = {
    "sim": ["sim", "--vehicle", NOFILE],
    "run": ["run", "--config", NOFILE],
    "preflight": ["preflight", "--config", NOFILE],
    "config-check": ["config", "check", NOFILE],
    "workspace": ["workspace", "--vehicle", NOFILE, "--out", "/nonexistent/out"],
    "monitor": ["monitor", "--password-file", NOFILE],
    "replay": ["replay", NOFILE],
    "campaign": ["campaign", NOFILE],
    "plot": ["plot", NOFILE],
    "sitl-serve": ["sitl", "serve", "--vehicle", NOFILE],
    "telemetry-schema": ["telemetry", "schema", "--topic", "no-such-topic"],
    "bench": ["bench", "no-such-bench"],
    "servo-emulate": ["servo", "emulate", "--ids", "999"],
    **{f"servo-{k}": v for k, v in SERVO_BASE.items()},
}

# (base, option, kind): every numeric option of every subcommand.
NUMERIC = [
    ("sim", "--slope", "float"),
    ("sim", "--roof-heading", "float"),
    ("sim", "--max-wall-s", "float"),
    ("sim", "--speed", "float"),
    ("sim", "--seed", "int"),
    ("sim", "--port", "int"),
    ("sitl-serve", "--seed", "int"),
    ("sitl-serve", "--mavlink-port", "int"),
    ("workspace", "--samples", "int"),
    ("monitor", "--refresh-hz", "float"),
    ("monitor", "--foxglove", "int"),
    ("sim", "--foxglove", "int"),
    ("replay", "--from", "float"),
    ("replay", "--to", "float"),
    ("campaign", "--jobs", "int"),
    ("campaign", "--seeds", "int"),
    ("campaign", "--max-wall-s", "float"),
    *[(f"servo-{k}", "--baud", "int") for k in SERVO_BASE],
    *[(f"servo-{k}", "--margin-ms", "float") for k in SERVO_BASE],
    ("servo-scan", "--retries", "int"),
    ("servo-write", "--value", "int"),
    ("servo-move", "--position", "int"),
    ("servo-move", "--speed", "int"),
    ("servo-set-baud", "--new-baud", "int"),
]
# Values that parse but are out of range (the command itself must refuse them, with exit 2).
OUT_OF_RANGE = [
    ("sim", "--slope", ["-1", "61", "1e308", "nan", "inf", "-inf"]),
    ("sim", "--roof-heading", ["-361", "361", "1e308", "nan", "inf"]),
    ("sim", "--max-wall-s", ["0", "-5", "0.5", "86401", "nan", "inf"]),
    ("sim", "--speed", ["0", "-1", "0.01", "1001", "nan", "inf"]),
    ("sim", "--seed", ["-1", str(2**32), str(10**40)]),
    ("sitl-serve", "--seed", ["-1", str(2**32), str(10**40)]),
    ("sitl-serve", "--mavlink-port", ["0", "-1", "1023", "65536", str(10**30)]),
    ("workspace", "--samples", ["0", "-1", "99", "5000001", str(10**30)]),
    ("monitor", "--refresh-hz", ["0", "-1", "nan", "inf", "1000"]),
    ("monitor", "--foxglove", ["-1", "65536", str(10**30)]),
    ("sim", "--foxglove", ["-1", "65536", str(10**30)]),
    ("campaign", "--jobs", ["0", "-1", "257", str(10**30)]),
    ("campaign", "--seeds", ["0", "-3", "1001"]),
    ("campaign", "--max-wall-s", ["0", "0.5", "nan", "inf", "-inf", "1e9"]),
    *[(f"servo-{k}", "--baud", ["0", "-5", "1", "9599", "3000001", str(10**30)]) for k in SERVO_BASE],
    *[(f"servo-{k}", "--margin-ms", ["0", "-1", "nan", "inf", "1001"]) for k in ("ping", "scan", "read")],
    ("servo-scan", "--retries", ["-1", "4", "100"]),
    ("servo-write", "--value", ["70000", "-40000", str(10**30)]),
    ("servo-set-baud", "--new-baud", ["0", "-1", "12345", "3000000"]),
]
SERVO_ID_BAD = ["-1", "254", "255", "300", "abc", "", "1.0", "0x100", "9" * 100, "nan"]


def _with(base: str, option: str, value: str, joined: bool = False) -> list[str]:
    """BASE with OPTION set to VALUE; `joined` passes `--opt=value`, so a value such as '-inf' reaches the
    command's range check instead of argparse taking it for a flag."""
    argv = list(BASES[base])
    if option in argv:  # replace the base's own value of this option
        i = argv.index(option)
        if joined:
            del argv[i : i + 2]
            return [*argv, f"{option}={value}"]
        argv[i + 1] = value
        return argv
    return [*argv, f"{option}={value}"] if joined else [*argv, option, value]


# The message of the check that must refuse a value, per (base, option): by default the command's own
# range check ("--slope must be within 0..60", "--margin-ms must be in (0, 1000]"). These three say it
# in other words (the first two do not name the option: see the report of issue #22).
RANGE_MESSAGE = {
    ("servo-write", "--value"): "does not fit a sign-magnitude field",
    ("servo-set-baud", "--new-baud"): "not supported; one of",
    ("servo-scan", "--retries"): "argument --retries: invalid choice",
}


OPTIONAL_VALUE = {"--foxglove"}


def _range_message(base: str, option: str) -> str:
    return RANGE_MESSAGE.get((base, option), f"{option} must be ")


# A case: the command line, the exit codes allowed, and a pattern the last message line must match.
Case = tuple[list[str], tuple[int, ...], str]


def _numeric_cases() -> list[Case]:
    cases: list[Case] = []
    for base, option, kind in NUMERIC:
        # argparse's conversion ("argument --seed: invalid int value", "argument --slope: expected one
        # argument" for '-inf') or, for a value that parses (e.g. '1e400' -> inf), the range check: both
        # name the option, the base's own failure ("cannot read") does not.
        own = rf"argument {re.escape(option)}: |{re.escape(_range_message(base, option))}"
        for value in BAD_INTS if kind == "int" else BAD_FLOATS:
            # An option whose value is optional (`--foxglove [PORT]`) takes no value before '--' (the end
            # of the options, argparse), which is then refused as an argument of its own.
            ok = own + "|unrecognized arguments: --$" if option in OPTIONAL_VALUE and value == "--" else own
            cases.append((_with(base, option, value), (2,), ok))
    return cases


def _range_cases() -> list[Case]:
    return [
        (_with(b, o, v, joined=True), (2,), re.escape(_range_message(b, o)))
        for b, o, values in OUT_OF_RANGE
        for v in values
    ]


def _id(case: Case) -> str:
    return " ".join(a if len(a) <= 20 else a[:17] + "..." for a in case[0])


NUMERIC_CASES = _numeric_cases()
RANGE_CASES = _range_cases()


@pytest.mark.parametrize("case", NUMERIC_CASES, ids=[_id(c) for c in NUMERIC_CASES])
def test_bad_numbers_are_usage_errors(case: Case) -> None:
    argv, codes, own = case
    run = run_cli(argv)
    assert_clean_failure(run, codes)
    assert re.search(own, run.last_err_line), f"not refused by its own check: {run.last_err_line!r}"


@pytest.mark.parametrize("case", RANGE_CASES, ids=[_id(c) for c in RANGE_CASES])
def test_out_of_range_numbers_are_usage_errors(case: Case) -> None:
    argv, codes, own = case
    run = run_cli(argv)
    assert_clean_failure(run, codes)
    assert re.search(own, run.last_err_line), f"not refused by its range check: {run.last_err_line!r}"


@pytest.mark.parametrize("base", sorted(BASES))
@pytest.mark.parametrize("flag", ["--bogus-flag", "--slope=1", "-z", "---", "--" + "x" * 5000])
def test_unknown_flags_are_usage_errors(base: str, flag: str) -> None:
    argv = [*BASES[base], flag]
    if base == "sim" and flag == "--slope=1":
        argv = [*BASES["run"], flag]  # sim has a --slope
    assert_clean_failure(run_cli(argv), (2,))


@pytest.mark.parametrize("servo_cmd", sorted(SERVO_BASE))
@pytest.mark.parametrize("value", SERVO_ID_BAD)
def test_bad_servo_ids_are_usage_errors(servo_cmd: str, value: str) -> None:
    run = run_cli(_with(f"servo-{servo_cmd}", "--id", value))
    assert_clean_failure(run, (2,))
    assert "servo ID" in run.last_err_line or "argument --id" in run.last_err_line


@pytest.mark.parametrize("base", sorted(BASES))
def test_missing_files_and_ports_fail_cleanly(base: str) -> None:
    # The bases themselves: a missing config, log, campaign file, port or an unknown name.
    run = run_cli(BASES[base])
    assert_clean_failure(run)
    if base.startswith("servo-") and base != "servo-emulate":
        assert run.code == 1 and "cannot open servo port" in run.last_err_line


EMPTY_STRINGS = [
    ["sim", "--scenario", ""],
    ["sim", "--vehicle", ""],
    ["sim", "--mission", ""],
    ["sim", "--mode-3d", ""],
    ["run", "--config", ""],
    ["preflight", "--config", ""],
    ["config", "check", ""],
    ["config", "check", NOFILE, "--kind", ""],
    ["workspace", "--vehicle", ""],
    ["replay", ""],
    ["replay", NOFILE, "--input", ""],
    ["replay", NOFILE, "--set", ""],
    ["replay", NOFILE, "--set", "="],
    ["replay", NOFILE, "--torque-scale-nm", ""],
    ["campaign", ""],
    ["plot", ""],
    ["sitl", "serve", "--scenario", ""],
    ["sitl", "serve", "--servo-link", ""],
    ["sitl", "serve", "--summary", ""],
    ["sitl", "serve", "--vehicle", ""],
    ["bench", ""],
    ["telemetry", "schema", "--topic", ""],
    ["monitor", "--vehicle", "", "--password-file", NOFILE],
    ["servo", "ping", "--port", "", "--id", "1"],
    ["servo", "read", "--port", NOFILE, "--id", "1", "--reg", ""],
    ["servo", "scan", "--port", NOFILE, "--ids", ""],
    ["servo", "emulate", "--ids", ""],
    [""],
]


@pytest.mark.parametrize("argv", EMPTY_STRINGS, ids=[" ".join(a) or "(empty)" for a in EMPTY_STRINGS])
def test_empty_strings_fail_cleanly(argv: list[str]) -> None:
    assert_clean_failure(run_cli(argv))


MISSING_REQUIRED = [
    ["config"],
    ["config", "check"],
    ["servo"],
    ["servo", "ping"],
    ["servo", "ping", "--port", NOFILE],
    ["servo", "read", "--port", NOFILE, "--id", "1"],
    ["servo", "write", "--port", NOFILE, "--id", "1", "--reg", "Goal_Position"],
    ["servo", "move", "--port", NOFILE, "--id", "1"],
    ["servo", "torque", "--port", NOFILE, "--id", "1"],
    ["servo", "torque", "--port", NOFILE, "--id", "1", "maybe"],
    ["servo", "set-baud", "--port", NOFILE, "--id", "1"],
    ["telemetry"],
    ["replay"],
    ["campaign"],
    ["plot"],
    ["bench"],
    ["sitl"],
    ["sitl", "serve", "--scenario", "no-such-scenario"],
    ["sitl", "serve", "--servo-link", "/nonexistent/dir/servos"],
    ["sitl", "serve", "--servo-link", "/etc/hostname"],
    ["sitl", "serve", "--summary", "/nonexistent/dir/summary.json"],
    ["sitl", "serve", "--param", "COM_OF_LOSS_T"],
    ["sitl", "serve", "--param", "COM_OF_LOSS_T=nan"],
    ["sitl", "serve", "--param", "=1"],
    ["sitl", "serve", "--param", "NO_SUCH_PARAM=1"],
    ["sitl", "serve", "--dead-servo", "999"],
    ["sim", "--slope"],
    ["sim", "--scenario", "x", "--slope", "10"],
    ["replay", NOFILE, "--torque-scale-nm", "1", "2"],
    ["replay", NOFILE, "--torque-scale-nm", "nan", "1", "1"],
    ["replay", NOFILE, "--torque-scale-nm", "-1", "1", "1"],
    ["replay", NOFILE, "--set", "observer.gain_rad_s"],
    ["servo", "write", "--port", NOFILE, "--id", "1", "--reg", "ID", "--value", "3"],  # EEPROM without --yes
    [
        "servo",
        "write",
        "--port",
        NOFILE,
        "--id",
        "1",
        "--reg",
        "Present_Position",
        "--value",
        "3",
    ],  # read-only
    ["servo", "set-id", "--port", NOFILE, "--id", "1", "--new-id", "2"],  # no --yes
    ["servo", "read", "--port", NOFILE, "--id", "1", "--reg", "99999"],
    ["servo", "read", "--port", NOFILE, "--id", "1", "--reg", "No_Such_Register"],
    ["servo", "scan", "--port", NOFILE, "--ids", "1-"],
    ["servo", "scan", "--port", NOFILE, "--ids", "300-400"],
    ["servo", "emulate", "--ids", "1,1"],
    ["servo", "emulate", "--ids", "a,b"],
]


@pytest.mark.parametrize("argv", MISSING_REQUIRED, ids=[" ".join(a) for a in MISSING_REQUIRED])
def test_missing_or_contradictory_arguments_fail_cleanly(argv: list[str]) -> None:
    assert_clean_failure(run_cli(argv))


# --set values are YAML: the same bounds as a config file (these used to raise RecursionError/YAMLError).
SET_VALUES = ["[" * 5000, "[", "{a: 1", "&a [*a]", "9" * 5000, "!!python/object:os.system x", "\t", "a: b: c"]


@pytest.mark.parametrize("value", SET_VALUES, ids=[v[:12] for v in SET_VALUES])
def test_replay_set_values_are_bounded(value: str) -> None:
    run = run_cli(["replay", NOFILE, "--set", f"observer.gain_rad_s={value}"])
    assert_clean_failure(run, (2,))
    assert "--set" in run.last_err_line


TOKENS = st.sampled_from(
    [
        "sim",
        "run",
        "config",
        "check",
        "servo",
        "ping",
        "scan",
        "replay",
        "campaign",
        "plot",
        "monitor",
        "sitl",
    ]
)
JUNK = st.text(alphabet=st.characters(exclude_categories=["Cs"]), max_size=30)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cmd=TOKENS, junk=st.lists(JUNK, min_size=1, max_size=4))
def test_random_junk_after_a_subcommand_never_crashes(cmd: str, junk: list[str]) -> None:
    # Random words after a real subcommand, always with a bogus flag so nothing can actually run (a help
    # request, -h or an abbreviation of --help, is answered before the bogus flag is seen: exit 0).
    assume(not any(j.startswith("-h") or (j.startswith("--h") and "--help".startswith(j)) for j in junk))
    run = run_cli([cmd, *junk, "--definitely-not-a-flag"])
    assert_clean_failure(run, (2,))


@settings(max_examples=100, deadline=None)
@given(value=st.one_of(st.floats(), st.integers(min_value=-(10**30), max_value=10**30).map(float)))
def test_any_slope_outside_the_range_is_refused(value: float) -> None:
    import math

    if math.isfinite(value) and 0.0 <= value <= 60.0:
        return  # a valid slope would fly: not a bad-input case
    run = run_cli(["sim", f"--slope={value!r}", "--vehicle", NOFILE])
    assert_clean_failure(run, (2,))
    assert "--slope must be within" in run.last_err_line


# --- a few real processes: the installed entry point, stdout/stderr as a user sees them ------------------

UAMFLIGHT = Path(sys.executable).with_name("uamflight")
SUBPROCESS_CASES = [
    (["sim", "--slope", "nan"], 2, "--slope must be within"),
    (["config", "check", NOFILE], 2, "cannot read"),
    (["servo", "ping", "--port", NOFILE, "--id", "1", "--baud", "0"], 2, "--baud must be within"),
    (["replay", NOFILE, "--set", "observer.gain_rad_s=" + "[" * 3000], 2, "nested deeper"),
    (["no-such-command"], 2, "invalid choice"),
]


@pytest.mark.parametrize(
    "argv,code,text", SUBPROCESS_CASES, ids=[c[0][0] + "-" + c[2][:10] for c in SUBPROCESS_CASES]
)
def test_real_process_exit_code_and_message(argv: list[str], code: int, text: str) -> None:
    proc = subprocess.run([str(UAMFLIGHT), *argv], check=False, capture_output=True, text=True, timeout=60)
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr
    assert text in proc.stderr
