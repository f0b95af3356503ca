"""uamflight_sim.plant.faults on its own (no PyBullet): the injector's effects per step and its gyro
faults."""

from __future__ import annotations

import pytest

from uamflight_sim.plant.faults import NO_EFFECTS, FaultInjector, injector_for
from uamflight_sim.scenario import FaultsConfig, Scenario

IDS = (11, 32, 13, 1, 2, 3)
GYRO_HZ = 250.0


def _injector(faults: dict[str, object], seed: int = 1) -> FaultInjector:
    return FaultInjector(FaultsConfig.model_validate(faults), IDS, GYRO_HZ, seed)


def test_no_world_side_fault_no_injector() -> None:
    assert injector_for(Scenario(), IDS, 1) is None
    bus_only = Scenario.model_validate({"faults": {"servo_bus": {"timeout_rate": 0.1}}})
    assert injector_for(bus_only, IDS, 1) is None  # the bus faults are the app-side backend's
    dead = Scenario.model_validate({"faults": {"servo_bus": {"dead_servo_id": 13}}})
    assert injector_for(dead, IDS, 1) is not None


def test_gusts_act_during_their_window_only_and_add_up() -> None:
    inj = _injector(
        {
            "gusts": [
                {"at_s": 1.0, "force_ned_n": (0.0, 8.0, 0.0), "duration_s": 2.0},
                {"at_s": 2.0, "force_ned_n": (1.0, 0.0, 0.0), "duration_s": 0.5},
            ]
        }
    )
    assert inj.step(0.999, {}) is NO_EFFECTS
    assert inj.step(1.0, {}).gust_forces_ned_n == ((0.0, 8.0, 0.0),)
    assert inj.step(2.2, {}).gust_forces_ned_n == ((0.0, 8.0, 0.0), (1.0, 0.0, 0.0))
    assert inj.step(3.0, {}).gust_forces_ned_n == ()


def test_effects_are_the_same_object_while_nothing_changes() -> None:
    inj = _injector({"gusts": [{"at_s": 1.0, "force_ned_n": (0.0, 8.0, 0.0), "duration_s": 2.0}]})
    a = inj.step(1.0, {})
    assert inj.step(1.5, {}) is a
    assert inj.step(3.5, {}) is not a


def test_false_contact_at_a_fixed_time() -> None:
    inj = _injector({"false_contact": {"at_s": 5.0, "torque_body_nm": (0.0, -1.0, 0.0), "duration_s": 0.2}})
    assert inj.step(4.99, {}).torque_body_nm == (0.0, 0.0, 0.0)
    assert inj.step(5.0, {}).torque_body_nm == (0.0, -1.0, 0.0)
    assert inj.false_contact_s == 5.0
    assert inj.step(5.19, {}).torque_body_nm == (0.0, -1.0, 0.0)
    assert inj.step(5.2, {}).torque_body_nm == (0.0, 0.0, 0.0)


def test_false_contact_after_the_first_true_contact() -> None:
    inj = _injector({"false_contact": {"after_first_contact_s": 15.0, "duration_s": 0.15}})
    assert inj.step(100.0, {}).torque_body_nm == (0.0, 0.0, 0.0)  # no contact yet: never
    first = {"left": 40.0, "right": 42.0}
    assert inj.step(54.99, first).torque_body_nm == (0.0, 0.0, 0.0)
    assert inj.step(55.0, first).torque_body_nm == (1.0, 0.0, 0.0)  # 15 s after the earliest touch
    assert inj.false_contact_s == 55.0


def test_a_dead_servo_goes_limp_at_its_time() -> None:
    inj = _injector({"servo_bus": {"dead_servo_id": 13, "dead_at_s": 60.0}})
    assert inj.step(59.99, {}).limp_joints == ()
    assert inj.step(60.0, {}).limp_joints == (IDS.index(13),)  # right q3: joint 2
    unknown = _injector({"servo_bus": {"dead_servo_id": 99, "dead_at_s": 0.0}})
    assert unknown.step(10.0, {}).limp_joints == ()


def test_gyro_bias_jump_from_its_time() -> None:
    inj = _injector({"gyro": {"bias_jump_at_s": 2.0, "bias_jump_rad_s": (0.5, 0.0, -0.25)}})
    assert inj.gyro(1.99, 0.1, 0.2, 0.3) == (0.1, 0.2, 0.3)
    assert inj.gyro(2.0, 0.1, 0.2, 0.3) == pytest.approx((0.6, 0.2, 0.05))


def test_gyro_spikes_at_their_rate_on_one_axis_and_seeded() -> None:
    rate_hz, spike = 5.0, 10.0
    faults = {"gyro": {"spike_rate_hz": rate_hz, "spike_rad_s": spike}}
    inj = _injector(faults, seed=3)
    n = 25000  # 100 s of samples
    out = [inj.gyro(k / GYRO_HZ, 0.0, 0.0, 0.0) for k in range(n)]
    spiked = [s for s in out if s != (0.0, 0.0, 0.0)]
    assert len(spiked) == inj.spikes
    expected = n * rate_hz / GYRO_HZ  # Bernoulli per sample: 500, std ~ 22
    assert abs(inj.spikes - expected) < 4.0 * expected**0.5
    assert all(sorted(abs(v) for v in s) == [0.0, 0.0, spike] for s in spiked)
    again = _injector(faults, seed=3)
    assert [again.gyro(k / GYRO_HZ, 0.0, 0.0, 0.0) for k in range(n)] == out


def test_current_spikes_hit_one_servo_at_their_rate_and_seeded() -> None:
    faults = {"current": {"spike_servo_id": 11, "spike_rate_hz": 5.0, "spike_a": 2.0}}
    assert injector_for(Scenario.model_validate({"faults": faults}), IDS, 1) is not None
    base = [0.1, -0.2, 0.3, 0.4, -0.5, 0.6]
    runs = []
    for _ in range(2):
        inj = _injector(faults, seed=3)
        out = [inj.currents(0.01 * k, base, 0.01) for k in range(20_000)]  # 200 s of 100 Hz cycles
        runs.append(out)
        hit = [c for c in out if c != base]
        assert all(c[1:] == base[1:] and abs(abs(c[0] - base[0]) - 2.0) < 1e-12 for c in hit)
        assert inj.current_spikes == len(hit)
        assert 800 < len(hit) < 1200  # 5 Hz x 200 s
    assert runs[0] == runs[1]


def test_a_dead_current_sense_reads_zero_from_its_time() -> None:
    inj = _injector({"current": {"zero_servo_id": 1, "zero_at_s": 30.0}})
    cur = [0.1, -0.2, 0.3, 0.4, -0.5, 0.6]
    assert inj.currents(29.99, cur, 0.01) == cur
    assert inj.currents(30.0, cur, 0.01) == [0.1, -0.2, 0.3, 0.0, -0.5, 0.6]
    assert cur[3] == 0.4  # the caller's list is not changed


def test_the_companions_gyro_stream_falls_silent_from_its_time() -> None:
    inj = _injector({"gyro": {"silent_from_s": 20.0}})
    assert not inj.gyro_silent(19.996) and inj.gyro_silent(20.0) and inj.gyro_silent(100.0)
    assert not _injector({}).gyro_silent(100.0)
    assert injector_for(Scenario.model_validate({"faults": {"gyro": {"silent_from_s": 20.0}}}), IDS, 1)


@pytest.mark.sitl
def test_a_silent_gyro_stream_publishes_no_samples_while_the_autopilot_flies_on() -> None:
    """The world stops the companion's gyro samples (HIGHRES_IMU) at `silent_from_s`; the autopilot's own
    rate loop keeps its IMU (the vehicle stays in the air)."""
    from uamflight_sim.inprocess.run import run_sim

    sc = Scenario.model_validate({"faults": {"gyro": {"silent_from_s": 20.0}}})
    rep = run_sim(scenario=sc, seed=3)
    s = rep.summary
    assert s["disarmed"] and s["sim_time_s"] > 60.0, s
    assert s["pipeline"]["gyro_samples"] < 21.0 * sc.gyro_rate_hz
