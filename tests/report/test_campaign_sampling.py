"""What a campaign samples (`uavmrta.report.campaign`): scenario k depends on the seed, k and the
sampling alone; losses are Bernoulli(P) per robot at a uniform share of its predicted flight
time; the run id changes with everything that changes the flight. No flight is flown here."""

from __future__ import annotations

import numpy as np
import pytest

from uavmrta.mission.events import MissionEvent
from uavmrta.report.campaign import (
    LOSS_ITEM,
    PlanJob,
    Sampling,
    Scenario,
    parse_gps_noise_range,
    run_events,
    run_id,
    run_losses,
    sample_scenarios,
    scaled_gps_noise,
)
from uavmrta.sim.dynamics import GpsNoiseParams

JOB = PlanJob(
    label="p",
    text="{}",
    digest="d" * 64,
    robot_ids=("r1", "r2", "r3", "r4"),
    predicted_s=(300.0, 200.0, None, 100.0),  # r3 does not fly
)


def test_loss_draws_are_bernoulli_per_robot_at_a_uniform_share_of_the_flight() -> None:
    scenarios = sample_scenarios(3, 4000, Sampling(loss_prob=0.25), robots=4)
    lost = np.zeros(4)
    shares = []
    for s in scenarios:
        for n, share in s.losses:
            lost[n] += 1
            shares.append(share)
    # 4000 draws per robot: the share lost is within 3 standard deviations (0.02) of P
    assert np.all(np.abs(lost / 4000 - 0.25) < 0.021), lost / 4000
    assert min(shares) >= 0.0 and max(shares) < 1.0
    assert abs(np.mean(shares) - 0.5) < 0.02  # uniform over the flight
    assert sample_scenarios(3, 50, Sampling(loss_prob=0.0), robots=4)[7].losses == ()


def test_turning_losses_or_gps_noise_on_keeps_the_wind_and_flight_seed_of_each_scenario() -> None:
    plain = sample_scenarios(5, 20, Sampling(wind_m_s=(0.0, 6.0)))
    lossy = sample_scenarios(
        5, 20, Sampling(wind_m_s=(0.0, 6.0), gps_noise=(0.5, 2.0), loss_prob=0.3), robots=3
    )
    for a, b in zip(plain, lossy, strict=True):
        assert (a.wind_speed_m_s, a.wind_from_deg, a.flight_seed) == (
            b.wind_speed_m_s,
            b.wind_from_deg,
            b.flight_seed,
        )
    scales = [s.gps_noise_scale for s in lossy]
    assert all(0.5 <= g <= 2.0 for g in scales) and len(set(scales)) == 20
    assert all(s.gps_noise_scale == 1.0 for s in plain)


def test_a_robots_loss_draws_do_not_depend_on_how_many_robots_there_are() -> None:
    few = sample_scenarios(9, 200, Sampling(loss_prob=0.4), robots=2)
    many = sample_scenarios(9, 200, Sampling(loss_prob=0.4), robots=6)
    for a, b in zip(few, many, strict=True):
        assert a.losses == tuple((n, share) for n, share in b.losses if n < 2)


def test_losses_fall_in_the_predicted_flight_and_only_for_flying_robots() -> None:
    scenario = Scenario(0, 0.0, 0.0, 1, losses=((0, 0.5), (2, 0.1), (3, 0.999)))
    assert run_losses(JOB, scenario) == [("r4", 99.9), ("r1", 150.0)]  # in time order
    scripted = MissionEvent(120.0, "drain", "events[0]", robot=1, percent=10.0)
    events = run_events(PlanJob(**{**JOB.__dict__, "events": (scripted,)}), scenario)
    assert [(e.kind, e.at_s, e.robot, e.item) for e in events] == [
        ("lose", 99.9, 3, LOSS_ITEM),
        ("drain", 120.0, 1, "events[0]"),
        ("lose", 150.0, 0, LOSS_ITEM),
    ]


def test_the_run_id_changes_with_the_mode_the_losses_the_events_and_the_gps_noise() -> None:
    base = Scenario(0, 3.0, 90.0, 42)
    ids = {
        run_id(JOB, base),
        run_id(JOB, base, "central"),
        run_id(JOB, base, "decentralised"),
        run_id(JOB, Scenario(0, 3.0, 90.0, 42, losses=((1, 0.5),))),
        run_id(JOB, Scenario(0, 3.0, 90.0, 42, gps_noise_scale=2.0)),
        run_id(PlanJob(**{**JOB.__dict__, "events_sha256": "e" * 64}), base),
    }
    assert len(ids) == 6
    # not the scenario's number: the same flight in another campaign has the same id
    assert run_id(JOB, base) == run_id(JOB, Scenario(17, 3.0, 90.0, 42))
    # a robot that does not fly is never lost: its draw changes nothing
    assert run_id(JOB, Scenario(0, 3.0, 90.0, 42, losses=((2, 0.5),))) == run_id(JOB, base)


def test_the_gps_noise_scale_multiplies_every_standard_deviation() -> None:
    default, doubled = GpsNoiseParams(), scaled_gps_noise(2.0)
    assert doubled.bias_sigma_m == tuple(2.0 * v for v in default.bias_sigma_m)
    assert doubled.white_sigma_m == tuple(2.0 * v for v in default.white_sigma_m)
    assert doubled.velocity_sigma_m_s == 2.0 * default.velocity_sigma_m_s
    assert doubled.bias_time_constant_s == default.bias_time_constant_s
    assert scaled_gps_noise(1.0) == default
    assert parse_gps_noise_range("0:2") == (0.0, 2.0)
    for bad in ("2:1", "1", "a:b", "0:11", "nan:1", "-1:1"):
        with pytest.raises(ValueError):
            parse_gps_noise_range(bad)
