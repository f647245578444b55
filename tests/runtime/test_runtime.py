"""The runtime thread that owns engine and world: an edit while running keeps the state it can keep, concurrent
edits apply or fail cleanly, snapshots cannot be written to."""

from __future__ import annotations

import json
import re
import threading

import numpy as np
import pytest
from fastapi.testclient import TestClient

from finegrain.api.app import create_app
from finegrain.model import Unit, load_network
from finegrain.resources import default_network
from finegrain.runtime import Runtime, edits
from tests.waiting import until


@pytest.fixture()
def runtime():
    rt = Runtime(load_network(default_network()), seed=2, playing=False).start()
    yield rt
    rt.stop()


def test_an_edit_while_running_keeps_other_units_state_and_the_world(runtime):
    runtime.play()
    assert until(lambda: runtime.snapshot().tick > 0)
    runtime.pause()
    s1 = runtime.snapshot()
    assert s1.tick > 0
    runtime.apply(edits.AddUnit(unit=Unit(id="probe")))
    s2 = runtime.snapshot()
    assert s2.revision == s1.revision + 1 and s2.tick == s1.tick and s2.pose == s1.pose
    i1 = {u: k for k, u in enumerate(s1.unit_ids)}
    i2 = {u: k for k, u in enumerate(s2.unit_ids)}
    for uid in s1.unit_ids:
        assert s2.outputs[i2[uid]] == s1.outputs[i1[uid]]
        assert s2.activations[i2[uid]] == s1.activations[i1[uid]]
    runtime.play()
    assert until(lambda: runtime.snapshot().tick > s2.tick)  # the world goes on from where it was


def test_100_concurrent_edits_apply_or_fail_cleanly(runtime):
    with TestClient(create_app(runtime), base_url="http://127.0.0.1") as client:  # edits as they arrive: over REST
        runtime.play()
        start_tick = runtime.snapshot().tick
        results: list[int] = []
        lock = threading.Lock()

        def worker(w: int) -> None:
            for k in range(25):
                if k % 5 == 4:  # an invalid edit among the valid ones
                    r = client.post("/api/units", json={"id": f"w{w}.{k}", "update_on": ["nope"]})
                else:
                    r = client.post("/api/units", json={"id": f"w{w}.{k}"})
                with lock:
                    results.append(r.status_code)

        threads = [threading.Thread(target=worker, args=(w,)) for w in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert len(results) == 100 and set(results) <= {200, 422}
        accepted = results.count(200)
        assert accepted == 80
        r = client.get("/api/network")
        assert r.headers["etag"] == f'"{accepted}"'
        assert sum(1 for u in r.json()["units"] if u["id"].startswith("w")) == accepted
        assert until(lambda: runtime.snapshot().tick > start_tick) and runtime.alive


def test_snapshot_arrays_are_read_only(runtime):
    s = runtime.snapshot()
    with pytest.raises(ValueError):
        s.outputs[0] = 1.0
    assert isinstance(s.outputs, np.ndarray)


def test_an_import_runs_the_file_as_one_undoable_change_and_says_how_long_it_took(runtime):
    before, rev = runtime.network()
    raw = (default_network().parent / "paper_level1.json").read_bytes()
    done = runtime.import_network(raw, expected_revision=rev)
    level1 = load_network(default_network().parent / "paper_level1.json")
    assert runtime.network() == (level1, rev + 1) and done.revision == rev + 1
    assert (done.units, done.links) == (len(level1.units), len(level1.links))
    assert done.read_s > 0 and done.install_s > 0 and done.seconds == done.read_s + done.install_s
    assert re.fullmatch(rf"loaded {len(level1.units)} units, {len(level1.links)} links in \d+\.\d s "
                        r"\(read \d+\.\d s, installed \d+\.\d s\)", done.message())
    runtime.undo()
    assert runtime.network()[0] == before
    runtime.redo()
    assert runtime.network()[0] == level1


@pytest.mark.parametrize("big", [False, True], ids=["paper-size: a difference", "big: both kept whole"])
def test_an_import_and_edits_around_it_undo_and_redo_in_order(runtime, big):
    from finegrain.build.random_network import random_network_data
    from finegrain.runtime.undo import SWAP_OBJECTS

    before, _ = runtime.network()
    raw = (json.dumps(random_network_data(6_000, SWAP_OBJECTS, seed=3)).encode() if big
           else (default_network().parent / "paper_level1.json").read_bytes())
    runtime.import_network(raw)
    imported = runtime.network()[0]
    link = imported.links[0]
    runtime.apply(edits.PatchLink(source=link.source, target=link.target, weight=-0.25))
    edited = runtime.network()[0]
    assert edited.links[0].weight == -0.25
    assert runtime.history()["undo"][1]["ops"] == ["replace_network"]
    runtime.undo()
    assert runtime.network()[0] == imported
    runtime.undo()
    assert runtime.network()[0] == before
    # A big import keeps the networks themselves: nothing re-read or re-validated on undo.
    assert (runtime.network()[0] is before) == big
    runtime.redo()
    runtime.redo()
    assert runtime.network()[0] == edited


def test_an_import_message_groups_thousands():
    from finegrain.runtime.runtime import Imported

    assert Imported(3, 100_000, 862_000, 0.94, 0.31).message() == (
        "loaded 100,000 units, 862,000 links in 1.2 s (read 0.9 s, installed 0.3 s)")


def test_a_runtime_is_a_context_manager_that_starts_and_stops_its_thread():
    with Runtime(load_network(default_network()), seed=2, playing=False) as rt:
        assert rt.alive
        assert rt.single_step(3).tick == 3  # a command through the thread's queue
    assert not rt.alive
