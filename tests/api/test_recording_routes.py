"""The recording through the REST API, against a real runtime thread: going back to a tick in the middle and
playing on repeats the recorded ticks bit for bit (also with VMT noise and dropout drawn from the episode's
generator); an edit made there makes the run diverge; ticks, steps, export and errors."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from finegrain.api.app import create_app
from finegrain.model import load_network
from finegrain.runtime import Runtime

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"
END = 600  # 30 s at 20 Hz
MIDDLE = 300


def _client(**kw) -> tuple[TestClient, Runtime]:
    rt = Runtime(load_network(PAPER), playing=False, **kw).start()
    return TestClient(create_app(rt), base_url="http://127.0.0.1"), rt


def _play(client: TestClient, ticks: int) -> None:
    r = client.post("/api/sim/step", json={"ticks": ticks})
    assert r.status_code == 200, r.text


def _recorded(client: TestClient, first: int, last: int) -> dict:
    """Every recorded pose and unit output of ticks ``first`` to ``last``: the .npz export, exact."""
    r = client.get("/api/recording/export", params={"format": "npz", "from": first, "to": last})
    assert r.status_code == 200, r.text
    with np.load(io.BytesIO(r.content)) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.slow
@pytest.mark.parametrize("noise", [{}, {"vmt_noise": 0.5, "vmt_dropout": 0.2}], ids=["exact", "vmt_noise"])
def test_rewind_to_the_middle_and_play_on_repeats_every_tick_bit_for_bit(noise):
    client, rt = _client(**noise)
    with client:
        _play(client, END)
        first_run = _recorded(client, 0, END)
        ticks = {t: client.get(f"/api/recording/ticks/{t}").json() for t in (MIDDLE + 1, END - 1, END)}
        end_state = client.get("/api/state").json()
        assert client.get("/api/recording").json()["last_tick"] == END

        r = client.post("/api/sim/rewind", json={"tick": MIDDLE})
        assert r.status_code == 200, r.text
        assert r.json()["tick"] == MIDDLE and r.json()["playing"] is False
        info = client.get("/api/recording").json()
        assert info["last_tick"] == MIDDLE and all(m["tick"] <= MIDDLE for m in info["marks"])
        assert client.get(f"/api/recording/ticks/{MIDDLE + 1}").status_code == 404  # later ticks are dropped
        state = client.get("/api/state").json()
        assert state["tick"] == MIDDLE
        assert [state["vehicle"][k] for k in ("x", "y", "heading_rad")] == \
            client.get(f"/api/recording/ticks/{MIDDLE}").json()["pose"]

        _play(client, END - MIDDLE)
        second_run = _recorded(client, 0, END)
        assert set(second_run) == set(first_run)
        for key, values in first_run.items():
            assert np.array_equal(values, second_run[key], equal_nan=values.dtype.kind == "f"), key
        for t, tick in ticks.items():
            assert client.get(f"/api/recording/ticks/{t}").json() == tick
        again = client.get("/api/state").json()
        assert again["vehicle"] == end_state["vehicle"] and again["units"] == end_state["units"]  # float64, all
        if noise:
            assert again["metrics"]["vmt_count"] < END // 10  # dropout drew from the episode's generator
    rt.stop()


def test_an_edit_after_going_back_makes_the_run_diverge_from_there():
    client, rt = _client()
    with client:
        _play(client, 200)
        before = _recorded(client, 0, 200)
        assert client.post("/api/sim/rewind", json={"tick": 100}).status_code == 200
        into = [link for link in rt.snapshot().network.links if link.target == "turn_choices.7"]
        edits = [{"op": "patch_link", "source": link.source, "target": link.target, "weight": 1.0} for link in into]
        assert client.post("/api/edits", json={"edits": edits}).status_code == 200
        _play(client, 100)
        after = _recorded(client, 0, 200)
        assert np.array_equal(after["x"][:101], before["x"][:101])  # up to where it went back: as it was
        assert not np.array_equal(after["x"][101:], before["x"][101:])
        info = client.get("/api/recording").json()
        assert [m["kind"] for m in info["marks"] if m["tick"] == 100][-2:] == ["rewind", "edit"]
    rt.stop()


def test_ticks_steps_and_errors():
    client, rt = _client()
    with client:
        _play(client, 40)
        info = client.get("/api/recording").json()
        assert (info["first_tick"], info["last_tick"], info["dt"]) == (0, 40, 0.05) and info["bytes"] > 0
        vmt_ticks = [m["tick"] for m in info["marks"] if m["kind"] == "vmt"]
        assert vmt_ticks[:4] == [0, 10, 20, 30]
        tick = client.get("/api/recording/ticks/21").json()
        assert set(tick) == {"tick", "time_s", "revision", "pose", "turn_cmd_deg", "speed_cmd_mps", "units"}
        assert tick["tick"] == 21 and tick["time_s"] == pytest.approx(1.05) and len(tick["pose"]) == 3
        assert set(tick["units"]) == set(rt.snapshot().unit_ids)
        steps = client.get("/api/recording/ticks/21/steps").json()
        assert [s["step"] for s in steps] == list(range(len(steps))) and len(steps) > 2
        assert steps[-1]["units"] == tick["units"]  # the steps end in the recorded state
        # The tick after a VMT: the new LENGTH tags pass SAFE TRAJECTORY in one of its steps.
        vmt_steps = client.get("/api/recording/ticks/21/steps").json()
        assert any(u["tags"] for s in vmt_steps for uid, u in s["units"].items() if uid.startswith("safe_trajectory"))
        for path in ("/api/recording/ticks/41", "/api/recording/ticks/99/steps"):
            r = client.get(path)
            assert r.status_code == 404 and "not recorded" in r.json()["detail"][0]["message"]
        assert client.post("/api/sim/rewind", json={"tick": 41}).status_code == 404
        assert client.post("/api/sim/rewind", json={"tick": -1}).status_code == 422
        assert client.post("/api/sim/rewind", json={"tick": "3"}).status_code == 422
        assert client.get("/api/recording/export", params={"format": "xls"}).status_code == 422
        assert client.get("/api/recording/export", params={"from": 5, "to": 3}).status_code == 422
        assert client.get("/api/state").json()["tick"] == 40  # refused calls changed nothing
        csv = client.get("/api/recording/export", params={"format": "csv", "from": 10, "to": 12})
        assert csv.headers["content-type"].startswith("text/csv")
        lines = csv.text.splitlines()
        assert lines[0].split(",")[:8] == ["tick", "time_s", "x", "y", "heading_rad", "turn_cmd_deg",
                                           "speed_cmd_mps", "vmt_new"]
        assert [line.split(",")[0] for line in lines[1:]] == ["10", "11", "12"]
    rt.stop()
