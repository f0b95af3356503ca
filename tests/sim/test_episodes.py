"""Ground truth of the contacts (uamflight_sim.inprocess.episodes): latency from a contact's first touch,
the roof's force at an instant."""

from __future__ import annotations

import pytest

from uamflight_sim.inprocess.episodes import EPISODE_GAP_S, ContactEpisodes


def _episodes() -> ContactEpisodes:
    ep = ContactEpisodes()
    # The right end-effector chatters on the roof from 10.0 s (touch, off, touch ...), presses from 10.2 s;
    # a second contact 5 s later.
    touching = {10.0, 10.005, 10.05, 10.1, 10.105} | {round(10.2 + 0.005 * k, 3) for k in range(200)}
    touching |= {round(15.0 + 0.005 * k, 3) for k in range(100)}
    for k in range(int(20.0 / 0.005)):
        t = round(0.005 * k, 3)
        on = t in touching
        ep.update(t, {"right_ee"} if on else set(), {"right": 2.0 * (t - 10.0) if on else 0.0, "left": 0.0})
    return ep


def test_latency_counts_from_the_first_touch_of_a_chattering_contact() -> None:
    ep = _episodes()
    assert ep.onsets["right"][:3] == [10.0, 10.05, 10.1]
    assert ep.latency("right", 10.4) == pytest.approx(0.4)  # not from the last re-touch (10.2)
    assert ep.first_touch("right", 15.3) == 15.0  # 4.8 s after the first: another contact
    assert ep.latency("right", 9.9) is None and ep.latency("left", 10.4) is None
    assert EPISODE_GAP_S < 4.8


def test_force_at_is_the_mean_over_its_window() -> None:
    ep = _episodes()
    # 10.3 +- 0.025 s: 11 samples of the ramp 2 (t - 10): the mean is its value at 10.3.
    assert ep.force_at("right", 10.3) == pytest.approx(0.6, abs=1e-9)
    assert ep.force_at("right", 12.0) == 0.0
    assert ep.force_at("right", None) is None
    assert ContactEpisodes().force_at("right", 1.0) is None  # no force truth (the wire world)
