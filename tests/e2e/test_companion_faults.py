"""The short cases of the companion fault campaign (issue #21), on the wire path, as CI runs them.

`uamflight campaign sim/scenarios/faults-companion.yaml --sets loop-stall-1s,servo-unplug`: the app with
MAVSDK and the Feetech driver against the world in real time (about a minute for both). The other eight
cases fly 2-3 minutes each: `uamflight campaign sim/scenarios/faults-companion.yaml` (docs/reliability.md).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uamflight.cli import main
from uamflight_sim.campaign.results import read_records

# `alone`: real time (tests/e2e/test_wire.py).
pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.alone]

CAMPAIGN = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "faults-companion.yaml"


def test_a_1_s_loop_stall_and_an_unplugged_adapter_end_as_written_down(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    rc = main(["campaign", str(CAMPAIGN), "--sets", "loop-stall-1s,servo-unplug", "--out", str(out)])
    printed = capsys.readouterr()
    assert rc == 0, printed.out + printed.err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome_as_expected"] == 2 and summary["crashes"] == 0
    assert summary["unsafe_endings"] == 0 and summary["logs_incomplete"] == 0 and summary["logs_checked"] == 2
    recs = {r["set"]: r for r in read_records(out / "results.jsonl")}
    for name, kind in (("loop-stall-1s", "loop_stall"), ("servo-unplug", "servo_unplug")):
        r = recs[name]
        (fault,) = r["companion"]
        probe = next(p["start_s"] for p in r["phases"] if p["name"] == "probe")
        # Injected 5 s into probing (sim time), and the mission's safe ending came after it.
        assert fault["kind"] == kind and fault["start_s"] == pytest.approx(probe + 5.0, abs=0.3)
        failsafe = next(p["start_s"] for p in r["phases"] if p["name"] == "failsafe")
        assert failsafe > fault["start_s"]
        assert r["disarmed"] is True and r["false_contacts"] == 0
    # The stall is the loop's: the autopilot saw no setpoint for longer than COM_OF_LOSS_T (0.5 s).
    stall = recs["loop-stall-1s"]["companion"][0]
    assert stall["end_s"] - stall["start_s"] >= 1.0
    assert "replugged" in recs["servo-unplug"]["companion"][0]["note"]
    assert (out / "runs" / "servo-unplug-000" / "flight.mcap").stat().st_size > 0
