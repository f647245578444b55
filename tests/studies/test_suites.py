"""Golden episodes: a pinned suite passes on its network, and an edit that breaks some of its episodes lists
exactly those (each checked against a full run of its own)."""

from __future__ import annotations

from pathlib import Path

import pytest

from finegrain.model import load_network, network_to_data, validate_network
from finegrain.sim.controller import network_episode
from finegrain.sim.episode import run_episode
from finegrain.studies import Store, suites
from finegrain.studies.suites import Outcome, Suite, outcome_of, verdict

NETWORKS = Path(__file__).resolve().parents[2] / "networks"


def test_the_verdicts():
    suite = Suite(name="s", network="paper", episodes=[{"seed": 0, "scenario": "random", "difficulty": "easy",
                  "expected": {"reached_goal": True, "collisions": 0, "time_s": 30.0, "end": "goal"}}])
    ok = Outcome(reached_goal=True, collisions=0, time_s=30.0, end="goal")
    assert verdict(suite, ok, ok) == ("same", [])
    assert verdict(suite, ok, ok.model_copy(update={"time_s": 40.0})) == ("same", [])  # within 5 s + 20 %
    v, why = verdict(suite, ok, ok.model_copy(update={"time_s": 42.0}))
    assert v == "worse" and why == ["time 30.0 s -> 42.0 s (tolerance 11.0 s)"]
    assert verdict(suite, ok, Outcome(reached_goal=False, collisions=0, time_s=40.0, end="stuck"))[0] == "worse"
    assert verdict(suite, ok, ok.model_copy(update={"collisions": 1}))[1] == ["collisions 0 -> 1"]
    worse = Outcome(reached_goal=False, collisions=2, time_s=300.0, end="time")
    assert verdict(suite, worse, ok) == ("better", ["time -> reached", "collisions 2 -> 0"])


def broken_copy():
    """paper.json with the SAFE PATH votes made feeble: some episodes get much slower or fail."""
    data = network_to_data(load_network(NETWORKS / "paper.json"))
    for lk in data["links"]:
        if lk["source"].startswith("safe_path.") and lk["target"].startswith("turn_choices."):
            lk["weight"] = 0.1
    return validate_network(data)


@pytest.mark.slow
def test_ten_pinned_episodes_and_an_edit_that_breaks_some_lists_exactly_those(tmp_path):
    paper = load_network(NETWORKS / "paper.json")
    suite = suites.pin("ten", paper, "paper", seeds=range(5), scenarios=["random"], difficulties=["default", "hard"],
                       settings={"max_time": 120.0}, workers=2)
    store = Store(tmp_path / "f.db")
    suites.save(store, suite)
    assert suites.load(store, "ten") == suite and len(suite.episodes) == 10
    assert {r["verdict"] for r in suites.check(suite, paper, workers=2)} == {"same"}
    broken = broken_copy()
    results = suites.check(suite, broken, workers=2)
    listed = {r["label"] for r in results if r["verdict"] == "worse"}
    by_hand = set()
    for ep in suite.episodes:
        env, ctl = network_episode(broken, ep.episode_settings())
        got = outcome_of(run_episode(env, ctl, ep.seed))
        if verdict(suite, ep.expected, got)[0] == "worse":
            by_hand.add(ep.label)
    assert listed == by_hand and listed, listed


def test_a_missing_suite_names_the_known_ones(tmp_path):
    with pytest.raises(suites.SuiteError, match="no suite 'nope' \\(known: .*paper"):
        suites.load(Store(tmp_path / "f.db"), "nope")
