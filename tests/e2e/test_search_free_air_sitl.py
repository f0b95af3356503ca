"""The search moves fast through known free air (`search.skip_free_air`, mission/probing.py).

One search step lower, an arm's stroke that found nothing before is free air but for its last part: the
arm goes there at servo speed and strokes slowly only from there. The same 20.6 deg roof flown with and
without it: the strokes one step lower begin further along, the mission is shorter, the plane as good.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from uamflight.config import load_mission
from uamflight.config.loader import read_yaml
from uamflight.telemetry.log import read_log
from uamflight_sim.inprocess.run import RunOptions, run_sim

pytestmark = [pytest.mark.sitl, pytest.mark.slow]
CONFIG = Path(__file__).resolve().parents[2] / "config"


def _fly(tmp_path: Path, skip: bool) -> tuple[dict[str, object], list[dict[str, object]]]:
    data, _ = read_yaml(CONFIG / "mission.yaml")
    data["search"]["skip_free_air"] = skip
    # The time saved scales with 1/stroke speed (the skipped part is stroked at it otherwise): measured
    # at 0.1 m/s (4.3 s at 0.15 m/s, under this test's 5 s).
    data["probing"]["speed_m_s"] = 0.1
    mission_path = tmp_path / f"mission-{skip}.yaml"
    mission_path.write_text(yaml.safe_dump(data))
    mcap = tmp_path / f"flight-{skip}.mcap"
    s = run_sim(slope_deg=20.6, mission_path=mission_path, options=RunOptions(mcap_path=mcap)).summary
    begins = [m.data for m in read_log(mcap).topic("raw/stroke") if m.data["event"] == "begin"]
    return s, begins


def test_strokes_one_step_lower_skip_the_known_free_air_and_the_mission_is_shorter(tmp_path: Path) -> None:
    cfg = load_mission(CONFIG / "mission.yaml")
    start_z = {s: cfg.probing.start_body_m[s][2] for s in ("right", "left")}
    slow, slow_begins = _fly(tmp_path, skip=False)
    fast, fast_begins = _fly(tmp_path, skip=True)
    assert slow["outcome"] == fast["outcome"] == "landed"
    # Without it every gathering stroke begins at its start point; with it some begin well along.
    assert all(abs(b["p_ee_body_m"][2] - start_z[b["side"]]) < 0.01 for b in slow_begins[:3])  # type: ignore[index]
    skipped = [b for b in fast_begins if b["p_ee_body_m"][2] > start_z[b["side"]] + 0.1]  # type: ignore[index,operator]
    assert skipped, fast_begins
    assert fast["flight_time_s"] < slow["flight_time_s"] - 5.0, (fast["flight_time_s"], slow["flight_time_s"])
    assert abs(fast["incline_error_deg"]) < 1.0 and fast["false_contacts"] == 0  # type: ignore[arg-type]
