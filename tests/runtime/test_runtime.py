"""The runtime thread that owns engine and world: an edit while running keeps the state it can keep, concurrent
edits apply or fail cleanly, snapshots cannot be written to."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.api.app import create_app
from app.model import Unit, load_network
from app.resources import default_network
from app.runtime import Runtime, edits


@pytest.fixture()
def runtime():
    rt = Runtime(load_network(default_network()), seed=2, playing=False).start()
    yield rt
    rt.stop()


def test_an_edit_while_running_keeps_other_units_state_and_the_world(runtime):
    runtime.play()
    time.sleep(0.6)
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
    time.sleep(0.3)
    assert runtime.snapshot().tick > s2.tick  # the world goes on from where it was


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
        time.sleep(0.3)
        assert runtime.snapshot().tick > start_tick and runtime.alive


def test_snapshot_arrays_are_read_only(runtime):
    s = runtime.snapshot()
    with pytest.raises(ValueError):
        s.outputs[0] = 1.0
    assert isinstance(s.outputs, np.ndarray)
