"""A full log partition does not touch the flight: a SITL mission logging to /dev/full (ENOSPC on every
write, as a full disk) lands as without a log, and its summary says the log is not whole and why."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from uamflight_sim.inprocess.run import RunOptions, run_sim

pytestmark = [pytest.mark.sitl, pytest.mark.slow]
SCHEMA = json.loads((Path(__file__).resolve().parents[2] / "docs" / "sim-summary.schema.json").read_text())


def test_a_mission_logging_to_a_full_disk_lands_and_its_summary_says_so() -> None:
    logged = run_sim(slope_deg=20.6, seed=3, options=RunOptions(mcap_path=Path("/dev/full"))).summary
    bare = run_sim(slope_deg=20.6, seed=3).summary
    assert logged["outcome"] == bare["outcome"] == "landed"
    # The log changes nothing the mission decides: same contacts, same plane.
    assert logged["estimated_incline_deg"] == bare["estimated_incline_deg"]
    assert [c["t_s"] for c in logged["contacts"]] == [c["t_s"] for c in bare["contacts"]]
    log = logged["flight_log"]
    assert log["complete"] is False and log["write_error"] == "ENOSPC"
    # Every record of the flight reached the writer and was counted, none written (the mission's length
    # sets how many: 97k on the 20.6 deg roof since the search skips known free air, 147k before).
    assert log["messages_written"] == 0 and log["writer_lost"] == 0 and log["dropped"] == 0
    assert log["unwritten"] == log["records_queued"] > 50_000, log
    assert "flight_log" not in bare
    jsonschema.validate(logged, SCHEMA)
