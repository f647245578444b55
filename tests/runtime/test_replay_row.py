"""A study's row loaded into the live runtime: its version (an undoable change of the running network), its
settings and seed, run to the tick its failure began and paused there; played on to its end, the episode gives
the row's metrics exactly, every one of them."""

from __future__ import annotations

from pathlib import Path

import pytest

from finegrain.model import load_network, network_to_data
from finegrain.runtime import Runtime
from finegrain.sim.sweep import shortest_path_m
from finegrain.studies import Store, validate_spec
from finegrain.studies.compare import level_off
from finegrain.studies.service import StudyService

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"


def _played_to_the_end(rt: Runtime):
    snap = rt.snapshot()
    while snap.metrics["end"] == "running":
        snap = rt.single_step(500)
    return snap


@pytest.mark.slow
def test_rows_of_two_versions_replay_at_their_failure_and_end_with_their_metrics(tmp_path):
    paper = load_network(PAPER)
    top = max(b.level for b in paper.behaviors)
    service = StudyService(Store(tmp_path / "f.db"), workers=1)
    a = service.store.add_version(paper, message="paper").id
    b = service.store.add_version(level_off(paper, top), message=f"level {top} off").id
    spec = validate_spec({"name": "two versions", "networks": [a, b], "difficulties": ["hard"], "seeds": "0-1",
                          "settings": {"max_time": 60.0}})
    study = service.start(spec)
    assert service.wait(study, 300)
    rows = service.store.rows(study)
    assert len(rows) == 4 and any(not r["reached_goal"] for r in rows) and any(r["reached_goal"] for r in rows)
    rt = Runtime(level_off(paper, 1), seed=9, playing=False, studies=service)  # another network, another seed
    before = network_to_data(rt.network()[0])
    for r in sorted(rows, key=lambda r: r["version"] != b):  # the level-off rows first: the network changes
        assert rt.studies is not None
        out = rt.studies.replay(study, r["row"])
        snap = rt.snapshot()
        want = r["failure_tick"] or 0
        assert out["tick"] == snap.tick == want and not snap.playing
        assert rt.recording()["first_tick"] == 0 and rt.recording()["last_tick"] == want
        assert network_to_data(rt.network()[0]) == network_to_data(service.store.network(r["version"]))
        end = _played_to_the_end(rt)
        metrics = {**end.metrics, "shortest_m": round(shortest_path_m(end.terrain), 4)}
        assert metrics == r["metrics"], r["row"]
    rt.undo()
    rt.undo()  # two versions loaded: two undoable changes back to the network the runtime began with
    assert network_to_data(rt.network()[0]) == before
    service.close()


def test_a_row_of_a_failed_episode_is_refused_and_nothing_changes(tmp_path):
    service = StudyService(Store(tmp_path / "f.db"), workers=1)
    paper = load_network(PAPER)
    vid = service.store.add_version(paper, message="paper").id
    service.store.create_study("feedbeef0001", "one row", {}, 1, "0")
    service.store.add_row("feedbeef0001", {"row": 0, "network": "paper", "version": vid, "arbitration": "fusion",
                                           "scenario": "random", "difficulty": "default", "faults": "", "seed": 3,
                                           "error": "RuntimeError: the worker died", "metrics": {}})
    rt = Runtime(paper, playing=False, studies=service)
    rt.single_step(5)
    assert rt.studies is not None
    with pytest.raises(ValueError, match="row 0: the episode failed"):
        rt.studies.replay("feedbeef", 0)
    with pytest.raises(LookupError, match="no row 7"):
        rt.studies.replay("feedbeef", 7)
    assert rt.snapshot().tick == 5 and rt.snapshot().seed == 0
