"""A run counts only if every vehicle took part: one whose take-off fails makes it invalid; the
frontier processor's rate and latency are honoured whatever the strategy."""
import numpy as np
import pytest

from froshe_flight.cli import EXIT_INVALID, outcome_code
from froshe_flight.mavlink.dialect import mavlink as M
from froshe_flight.harness.explore import ExploreOptions, run_explore
from ground_station.report import summary_table
from missions.mission import State
from missions.strategies import STRATEGY_NAMES


def test_a_vehicle_whose_take_off_fails_makes_the_run_invalid(tmp_path):
    """Vehicle 0 loses a motor as it starts to climb: it never explores, vehicle 1 explores
    the area alone; the run is `invalid` (record, summary, exit status 4), never completed."""
    injected = []

    def fail_motor(t, fleet, missions):
        if not injected and missions[0].state == State.TAKEOFF:
            assert fleet.units[0].vehicle.fc.failures.inject(M.FAILURE_UNIT_SYSTEM_MOTOR,
                                                             M.FAILURE_TYPE_OFF, 1)
            injected.append(t)

    rec = run_explore(ExploreOptions(world="grass", area_m2=400, vehicles=2, seed=3, out=tmp_path,
                                     progress=False, time_cap_s=300, on_step=fail_motor),
                      log=lambda line: None)
    assert injected
    assert [v["explored"] for v in rec["vehicles"]] == [False, True]
    assert rec["fleet"]["explored_fraction"] >= 0.99          # vehicle 1 alone finished it
    assert (rec["valid"], rec["completed"], rec["status"]) == (False, False, "invalid")
    assert "vehicle 0 took no part in the exploration" in rec["reason"]
    assert outcome_code(rec) == EXIT_INVALID == 4
    assert summary_table(rec).splitlines()[-1].startswith("result: INVALID - vehicle 0 took no part")


@pytest.mark.parametrize("strategy", STRATEGY_NAMES)
def test_the_frontier_processor_rate_and_latency_hold_for_every_strategy(tmp_path, strategy):
    """At 0.5 Hz with 1.5 s latency the strategy gets one frontier set every 2 s, each from
    the map of 1.5 s before (counted on the run)."""
    rec = run_explore(ExploreOptions(world="grass", area_m2=400, vehicles=2, seed=1, strategy=strategy,
                                     out=tmp_path, progress=False, time_cap_s=300, frontier_hz=0.5,
                                     frontier_latency_s=1.5), log=lambda line: None)
    fp = rec["fleet"]["frontier_processor"]
    assert rec["completed"] and (fp["period_s"], fp["latency_s"]) == (2.0, 1.5) and fp["updates"] >= 4
    assert fp["interval_s"][0] >= 1.98 and fp["interval_s"][1] <= 2.02
    assert fp["age_s"] == [1.5, 1.5]


def test_by_default_frontiers_come_every_second_from_the_map_of_that_moment(tmp_path):
    rec = run_explore(ExploreOptions(world="grass", area_m2=400, vehicles=2, seed=1, strategy="greedy",
                                     out=tmp_path, progress=False, time_cap_s=300), log=lambda line: None)
    fp = rec["fleet"]["frontier_processor"]
    assert rec["completed"] and (fp["period_s"], fp["latency_s"], fp["age_s"]) == (1.0, 0.0, [0.0, 0.0])
    assert fp["interval_s"][0] >= 0.98 and fp["interval_s"][1] <= 1.02 and fp["updates"] >= 5


def test_the_goto_executor_brings_each_vehicle_to_rest_at_its_goal(tmp_path):
    """With `executor="goto"` a goal ends when the vehicle rests on it (within 0.5 m, under
    0.2 m/s), not when the strategy sends the next one: most goals end at rest."""
    rec = run_explore(ExploreOptions(world="grass", area_m2=400, vehicles=2, seed=1, strategy="greedy",
                                     out=tmp_path, progress=False, time_cap_s=300, executor="goto"),
                      log=lambda line: None)
    assert rec["completed"]
    goals = [v.get("goals", {}) for v in rec["vehicles"]]
    ended = sum(sum(g.values()) for g in goals)
    at_rest = sum(g.get("at_rest", 0) for g in goals)
    assert ended >= 3 and at_rest >= 0.6 * ended


def test_froshe_r_f_sets_its_frontier_processor_rate(tmp_path):
    """FroShe's r_f (params.toml) is read: at 0.5 Hz the coordinator hands it a frontier set
    every 2 s, and its own count of frontier updates agrees."""
    rec = run_explore(ExploreOptions(world="grass", area_m2=400, vehicles=2, seed=1, out=tmp_path,
                                     progress=False, time_cap_s=300, strategy_params={"r_f": 0.5}),
                      log=lambda line: None)
    fp = rec["fleet"]["frontier_processor"]
    assert rec["completed"] and fp["period_s"] == 2.0 and 1.98 <= fp["interval_s"][0]
    assert rec["strategy_trace"]["swarm_estimator"]["frontier_updates"] == fp["updates"] >= 5
