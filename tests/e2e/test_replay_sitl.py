"""A SITL run's flight log replays to the very same contacts and plane (unchanged parameters)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from uamflight.config import load_mission, load_vehicle
from uamflight.telemetry.replay_exact import replay_exact
from uamflight_sim.inprocess.run import RunOptions, run_sim

pytestmark = [pytest.mark.sitl, pytest.mark.slow]
CONFIG = Path(__file__).resolve().parents[2] / "config"


def test_replay_of_a_sitl_log_reproduces_contacts_and_plane(tmp_path: Path) -> None:
    mcap = tmp_path / "flight.mcap"
    rep = run_sim(slope_deg=20.6, seed=11, options=RunOptions(mcap_path=mcap))
    s = rep.summary
    assert s["landed"], s
    # The mission config the run used (its probing start came from the scenario; the pipeline did not).
    out = replay_exact(mcap, load_vehicle(), load_mission())
    assert not out["truncated_log"]
    assert [c["arm"] for c in out["contacts"]] == [c["arm"] for c in s["contacts"]]
    for got, flown in zip(out["contacts"], s["contacts"], strict=True):
        assert got["t_s"] == flown["t_s"]
        assert got["point_world_m"] == pytest.approx(flown["point_world_m"], abs=1e-12)
    assert out["surface"]["incline_deg"] == pytest.approx(s["estimated_incline_deg"], abs=1e-9)
    assert out["surface"]["heading_deg"] == pytest.approx(s["estimated_roof_heading_deg"], abs=1e-9)
    # A changed parameter changes the outcome: the replay is not a recording being played back.
    # The flight's contacts came from both channels; deaf thresholds on both find none (and the blocked
    # channel off: in the replay the deaf strokes press on past the flight's contacts, which it would catch).
    assert {c["method"] for c in s["contacts"]} <= {"torque", "load"}
    m = load_mission()
    stiff = m.model_copy(
        update={
            "detector": m.detector.model_copy(update={"threshold_nm": 5.0}),
            "load_detector": m.load_detector.model_copy(update={"threshold_n": 20.0}),
            "probing": m.probing.model_copy(update={"blocked_lag_m": 0.0, "max_press_torque_nm": 0.0}),
        }
    )
    assert replay_exact(mcap, load_vehicle(), stiff)["contacts"] == []


@pytest.mark.parametrize("fault_set", ["false-contact-active", "gyro-spikes-big"])
def test_replay_reproduces_the_confirmation_and_the_spike_filter(fault_set: str, tmp_path: Path) -> None:
    """The flight's unconfirmed rejection (a false impulse on the probing arm) and its dropped gyro spikes
    come out of the log the same: the replay runs the same filter and confirmer on the logged samples."""
    from uamflight.config.loader import read_yaml
    from uamflight_sim.campaign.spec import Campaign, expand

    faults = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "faults.yaml"
    data, _ = read_yaml(faults)
    for fault in data["sets"]:
        fault.pop("expect")
    spec = next(
        x for x in expand(Campaign.model_validate(data), faults.parent, seeds=1) if x.set_name == fault_set
    )
    mcap = tmp_path / "flight.mcap"
    s = run_sim(scenario=spec.scenario, options=RunOptions(mcap_path=mcap)).summary
    assert s["landed"] and s["false_contacts"] == 0, s
    out = replay_exact(mcap, load_vehicle(), load_mission())
    assert [(c["arm"], c["t_s"]) for c in out["contacts"]] == [(c["arm"], c["t_s"]) for c in s["contacts"]]
    # (the replay does not know which arm probed: compare the confirmation's rejections only)
    assert [r for r in out["rejected_contacts"] if r["why"] == "unconfirmed"] == [
        r for r in s["rejected_contacts"] if r["why"] == "unconfirmed"
    ]
    # and the load channel's rejections (it knows the probing arm from the log's strokes)
    assert [r for r in out["rejected_contacts"] if r["why"].startswith("load_")] == [
        r for r in s["rejected_contacts"] if r["why"].startswith("load_")
    ]
    assert out["gyro_dropped"] == s["pipeline"]["gyro_dropped"]
    if fault_set == "false-contact-active":
        # The impulse: the torque channel's confirmation rejects it (and the load channel's, when it felt it).
        assert [r["why"] for r in s["rejected_contacts"] if not r["why"].startswith("load_")] == [
            "unconfirmed"
        ]
    else:
        # Nearly every spike is dropped: they come at spike_rate_hz for as long as the app listens (a
        # little longer than the flight).
        rate_hz = spec.scenario.faults.gyro.spike_rate_hz
        assert s["pipeline"]["gyro_dropped"] > 0.8 * rate_hz * s["flight_time_s"], s["pipeline"]
    assert out["surface"]["incline_deg"] == pytest.approx(s["estimated_incline_deg"], abs=1e-9)


def test_replay_reproduces_blocked_contacts_and_the_blocked_confirmation(tmp_path: Path) -> None:
    """A steep roof with a less sensitive detector: the uphill arm's touch is confirmed by the blocked
    channel, and the last touch is found by it alone. The log's `raw/stroke` (the end-effector on each
    tick of a stroke) lets the replay re-run that channel: every contact, its method and its
    confirmation come out the same, and so do the rejections (the replay knows which arm probed)."""
    from uamflight.config.loader import read_yaml

    data, _ = read_yaml(CONFIG / "mission.yaml")
    data["detector"]["threshold_nm"] = 0.7
    data["load_detector"]["enabled"] = False  # the torque and blocked channels are under test here
    # The flight this test was built on (its last touch found by the blocked channel alone) took no level
    # from the pad; the level's replay is tested in test_refine_sitl.py.
    data["surface"]["level_from_ground"] = False
    data["search"]["skip_free_air"] = False  # nor the fast move through known free air (another search)
    data["after_contact"]["short_lift"] = False  # nor the short lift after a contact (another flight)
    data["probing"]["speed_m_s"] = (
        0.1  # nor faster strokes (at 0.15 m/s no touch waits for the blocked channel)
    )
    mission_path = tmp_path / "mission.yaml"
    mission_path.write_text(yaml.safe_dump(data))
    mcap = tmp_path / "flight.mcap"
    s = run_sim(slope_deg=42.5, mission_path=mission_path, options=RunOptions(mcap_path=mcap)).summary
    methods = [(c["method"], c["confirmed_by"]) for c in s["contacts"]]
    assert ("torque", "residual") in methods and ("torque", "blocked") in methods, methods
    assert ("blocked", "") in methods, methods
    out = replay_exact(mcap, load_vehicle(), load_mission(mission_path))
    keys = ("arm", "t_s", "method", "confirmed_t_s", "confirmed_by", "angle_deg")
    assert [{k: c[k] for k in keys} for c in out["contacts"]] == [
        {k: c[k] for k in keys} for c in s["contacts"]
    ]
    for got, flown in zip(out["contacts"], s["contacts"], strict=True):
        assert got["point_world_m"] == pytest.approx(flown["point_world_m"], abs=1e-12)
        assert got["tau_nm"] == pytest.approx(flown["tau_nm"], abs=1e-12)
    assert [(r["t_s"], r["why"]) for r in out["rejected_contacts"]] == [
        (r["t_s"], r["why"]) for r in s["rejected_contacts"]
    ]
    assert out["surface"]["incline_deg"] == pytest.approx(s["estimated_incline_deg"], abs=1e-9)
    # Without the blocked channel the replay finds the torque contacts only: it re-runs the channel.
    off = load_mission(mission_path)
    off = off.model_copy(update={"probing": off.probing.model_copy(update={"blocked_lag_m": 0.0})})
    assert "blocked" not in [c["method"] for c in replay_exact(mcap, load_vehicle(), off)["contacts"]]
