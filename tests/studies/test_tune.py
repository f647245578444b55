"""Tuning: patterns pick the links and units a user means, shared or one each; a search stores its trials,
resumes instead of starting over, and stores the winner as a version compared with its parent."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from finegrain.model import load_network
from finegrain.studies import Store
from finegrain.studies.spec import SpecError
from finegrain.studies.tune import Space, run_tune, trial_history, validate_tune_spec

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"


def spec(**search) -> dict:
    return {"name": "votes", "network": str(PAPER),
            "parameters": [{"links": "safe_path.* -> turn_choices.*", "low": 0.1, "high": 1.0},
                           {"units": "turn_choices.*", "field": "gain", "low": 0.5, "high": 1.5,
                            "shared": False}],
            "objective": {"seeds": "1000-1001", "difficulties": ["default"], "settings": {"max_time": 40.0}},
            "search": {"trials": 3, "validation_seeds": [2000, 2001], "top": 2, **search}}


def test_a_shared_pattern_is_one_value_and_an_unshared_one_a_value_each():
    net = load_network(PAPER)
    space = Space(validate_tune_spec(spec()), net)
    shared = [n for n in space.names if n.startswith("p0:")]
    assert shared == ["p0:safe_path.* -> turn_choices.*"] and len(space.targets[shared[0]]) == 15
    assert space.current()[shared[0]] == 0.6
    tuned = space.apply({shared[0]: 0.25})
    weights = {lk.weight for lk in tuned.links if lk.source.startswith("safe_path.")
               and lk.target.startswith("turn_choices.")}
    assert weights == {0.25} and net.links == load_network(PAPER).links  # the original is not changed
    # TURN CHOICES sum their votes (identity): a gain each makes each a linear unit with that gain.
    gains = [n for n in space.names if n.startswith("p1:")]
    assert len(gains) == 15 and space.current()[gains[3]] == 1.0
    unit = next(u for u in space.apply({gains[3]: 1.2}).units if u.id == "turn_choices.3")
    assert (unit.output.fn, unit.output.gain) == ("linear", 1.2)


@pytest.mark.parametrize("change, message", [
    ({"parameters": [{"links": "nothing.* -> turn_choices.*", "low": 0.0, "high": 1.0}]}, "picks nothing"),
    ({"parameters": [{"links": "a -> b", "low": 1.0, "high": 0.0}]}, "low 1.0 must be below high 0.0"),
    ({"parameters": [{"units": "safe_path.*", "low": 0.0, "high": 1.0}]}, "give the output field"),
    ({"parameters": [{"units": "safe_trajectory.*", "field": "theta", "low": 0.0, "high": 1.0}]},
     "unit 'safe_trajectory.0' has output 'piecewise', without 'theta'"),
    ({"search": {"trials": 2, "validation_seeds": [1000]}}, "seed 1000 is also a training seed"),
    ({"search": {"trials": 2, "validation_seeds": [5], "sampler": "grid"}}, "search.sampler"),
])
def test_bad_tuning_specs_name_the_field(change, message):
    with pytest.raises(SpecError, match=message):
        Space(validate_tune_spec({**spec(), **change}), load_network(PAPER))


@pytest.mark.slow
@pytest.mark.parametrize("sampler", ["tpe", "cmaes"])
def test_a_search_stores_trials_resumes_and_stores_the_winner(tmp_path, sampler):
    s = spec(sampler=sampler)
    s["parameters"] = s["parameters"][:1]
    store = Store(tmp_path / "f.db")
    seen: list = []
    result = run_tune(validate_tune_spec(s), store, workers=2, progress=seen.append)
    assert result["status"] == "done" and result["trials"] == 3 and [p["trial"] for p in seen] == [0, 1, 2]
    assert result["baseline"]["objective"] == seen[0]["objective"]  # trial 0 is the network as it was
    winner = store.version(result["version"])
    if result["unchanged"]:  # the network as it was won on the validation seeds: no new version
        assert winner.id == result["parent"] and result["validation"]["paired"] == []
    else:
        assert winner.parent == result["parent"] and "tuned 'votes'" in winner.message
        [pair] = result["validation"]["paired"]
        assert pair["seeds"] == 2 and store.study(result["validation"]["study"])["status"] == "done"
    history = trial_history(store, result["id"])
    assert [h["best"] for h in history] == sorted(h["best"] for h in history)
    again: list = []
    assert run_tune(validate_tune_spec(s), store, workers=2, progress=again.append) == result and not again
    more = {**s, "search": {**s["search"], "trials": 4}}
    bigger = run_tune(validate_tune_spec(more), store, workers=2, progress=again.append)
    assert bigger["trials"] == 4 and json.dumps(bigger)  # another spec: another search, JSON all through
