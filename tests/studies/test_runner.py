"""Studies run: rows as the old sweep computes them, resumed after a cancel with only the missing run, the same
on a process pool and on Ray, and every row replayable from what it holds."""

from __future__ import annotations

import threading
from dataclasses import asdict
from pathlib import Path

import pytest

from finegrain.model import load_network, network_to_data, validate_network
from finegrain.sim.sweep import run_one
from finegrain.studies import Store, StoreError, resolve, run_study, settings_of, summarize, validate_spec
from finegrain.studies.runner import METRIC_KEYS

NETWORKS = Path(__file__).resolve().parents[2] / "networks"


def weaker_copy(tmp_path: Path) -> Path:
    """paper.json with the SAFE PATH votes into TURN CHOICES weakened (a second version)."""
    data = network_to_data(load_network(NETWORKS / "paper.json"))
    for link in data["links"]:
        if link["source"].startswith("safe_path.") and link["target"].startswith("turn_choices."):
            link["weight"] = 0.3
    path = tmp_path / "weaker.json"
    path.write_text(__import__("json").dumps(data))
    validate_network(data)
    return path


def spec_of(tmp_path: Path, seeds: str, arbitrations=("fusion",), **settings):
    return validate_spec({"name": "test", "networks": [str(NETWORKS / "paper.json"), str(weaker_copy(tmp_path))],
                          "arbitrations": list(arbitrations), "seeds": seeds,
                          "settings": {"max_time": 60.0, **settings}})


def test_rows_are_the_sweeps_and_replay_from_what_they_hold(tmp_path):
    store = Store(tmp_path / "f.db")
    study = resolve(spec_of(tmp_path, "0-2"), store)
    record = run_study(study, store, workers=1)
    assert record["status"] == "done" and record["done"] == record["total"] == 6
    rows = store.rows(study.id)
    assert [(r["network"], r["seed"]) for r in rows] == [(n, s) for n in ("paper", "weaker") for s in range(3)]
    for r in rows:
        settings = settings_of(r["settings"])
        path = NETWORKS / "paper.json" if r["network"] == "paper" else tmp_path / "weaker.json"
        old = run_one(str(path), asdict(settings), r["seed"])
        assert {k: r[k] for k in METRIC_KEYS} == {k: old[k] for k in METRIC_KEYS}, r["row"]
        assert store.network(r["version"]) == load_network(path)
    # The same spec on the same networks is the same study; an edited file is another.
    assert resolve(spec_of(tmp_path, "0-2"), store).id == study.id


def test_a_cancelled_study_resumes_with_only_the_missing_episodes(tmp_path):
    store = Store(tmp_path / "f.db")
    study = resolve(spec_of(tmp_path, "0-3"), store)
    cancel, seen = threading.Event(), []

    def stop_after_three(done, total, row):
        seen.append(row)
        if done == 3:
            cancel.set()
    assert run_study(study, store, workers=1, progress=stop_after_three, cancel=cancel)["status"] == "cancelled"
    assert store.count_rows(study.id) == 3
    again: list = []
    record = run_study(study, store, workers=1, progress=lambda d, n, r: again.append((d, r and r["row"])))
    assert record["status"] == "done" and again[0] == (3, None)
    assert [row for _, row in again[1:]] == [3, 4, 5, 6, 7]
    whole = Store(tmp_path / "whole.db")
    run_study(resolve(spec_of(tmp_path, "0-3"), whole), whole, workers=1)
    assert store.rows(study.id) == whole.rows(study.id)


def test_a_missing_version_is_named(tmp_path):
    store = Store(tmp_path / "f.db")
    with pytest.raises(StoreError, match="no version 'deadbeef'"):
        resolve(validate_spec({"name": "x", "networks": ["deadbeef"], "seeds": "0-1"}), store)
    with pytest.raises(StoreError, match=r"networks\[0\]: no network file 'nope.json'"):
        resolve(validate_spec({"name": "x", "networks": ["nope.json"], "seeds": "0-1"}), store)


@pytest.mark.slow
def test_two_versions_two_arbitrations_40_seeds_pool_interrupted_resumed_and_on_ray(tmp_path):
    spec = spec_of(tmp_path, "0-39", arbitrations=("fusion", "priority"))
    store = Store(tmp_path / "pool.db")
    study = resolve(spec, store)
    cancel = threading.Event()
    run_study(study, store, workers=2, cancel=cancel, progress=lambda d, n, r: d >= 50 and cancel.set())
    interrupted = store.count_rows(study.id)
    assert 50 <= interrupted < 160
    ran: list = []
    assert run_study(study, store, workers=2, progress=lambda d, n, r: r and ran.append(r["row"]))["done"] == 160
    assert len(ran) == len(set(ran)) == 160 - interrupted
    rows = store.rows(study.id)
    for r in rows[::7]:  # the old sweep, on a sample of seeds of each cell
        path = NETWORKS / "paper.json" if r["network"] == "paper" else tmp_path / "weaker.json"
        old = run_one(str(path), asdict(settings_of(r["settings"])), r["seed"])
        assert {k: r[k] for k in METRIC_KEYS} == {k: old[k] for k in METRIC_KEYS}
    ray_store = Store(tmp_path / "ray.db")
    run_study(resolve(spec, ray_store), ray_store, backend="ray")
    assert ray_store.rows(study.id) == rows
    summary = summarize(rows)
    assert len(summary["cells"]) == 4 and {p["differs_in"] for p in summary["paired"]} == {"network", "arbitration"}
