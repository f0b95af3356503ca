"""After a contact the arm gets out of the way without the seed's 0.4 m climb (`after_contact.short_lift`).

The contacted arm goes back along its stroke (free air) and stays there while the search stays within
that height of its touch; when the other arm must search lower it is raised, after a climb only as
high as its swing needs to clear any roof up to 45 deg through the contact point (model.swing). The
same 20.6 deg roof flown with and without: the mission is shorter, the vehicle climbs less after the
first contact, nothing touches the roof outside a stroke (0 false contacts), the plane as good.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from uamflight.config.loader import read_yaml
from uamflight_sim.inprocess.run import run_sim

pytestmark = [pytest.mark.sitl, pytest.mark.slow]
CONFIG = Path(__file__).resolve().parents[2] / "config"


def _fly(tmp_path: Path, short: bool) -> tuple[dict[str, Any], float]:
    """The summary, and the most the vehicle rose above its height at the first contact until the
    second contact [m]."""
    data, _ = read_yaml(CONFIG / "mission.yaml")
    data["after_contact"]["short_lift"] = short
    mission_path = tmp_path / f"mission-{short}.yaml"
    mission_path.write_text(yaml.safe_dump(data))
    rep = run_sim(slope_deg=20.6, mission_path=mission_path)
    s = rep.summary
    t1, t2 = s["contacts"][0]["t_s"], s["contacts"][1]["t_s"]
    path = rep.trace["path"]
    zs = [p[2] for t, p in zip(path["t_s"], path["pos_ned_m"], strict=True) if t1 <= t <= t2]
    return s, zs[0] - min(zs)  # NED: up is -z


def test_the_short_lift_climbs_less_and_the_mission_is_shorter_with_the_same_plane(tmp_path: Path) -> None:
    seed, seed_rise = _fly(tmp_path, short=False)
    short, short_rise = _fly(tmp_path, short=True)
    assert seed["outcome"] == short["outcome"] == "landed"
    assert seed_rise > 0.3, seed_rise  # the seed's 0.4 m climb
    assert short_rise < 0.2, short_rise
    times = (short["flight_time_s"], seed["flight_time_s"])
    # The seed's climbs (0.4 m up and back at the 0.5 m/s setpoint slew, each with its settle): 10.9 s saved
    # with the arms at 0.5 rad/s, 9.8 s at the 0.8 rad/s default (the lifted arm's swing is faster too).
    assert times[0] < times[1] - 8.0, times
    assert short["false_contacts"] == 0 and abs(short["incline_error_deg"]) < 1.0
