"""The recorder of a real runtime: what a tick keeps and at which precision, the horizon, going back across
contacts and edits bit for bit, the network steps of a tick, marks, the recorded snapshot, the export."""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np
import pytest

from finegrain.cli import main as cli_main
from finegrain.model import load_network
from finegrain.runtime import RecordingError, Runtime, edits

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"


@pytest.fixture(scope="module")
def paper():
    return load_network(PAPER)


def _records(rt: Runtime, first: int, last: int) -> dict:
    with np.load(io.BytesIO(rt.export_recording("npz", first, last))) as z:
        return {k: z[k] for k in z.files}


def _same(a: dict, b: dict) -> bool:
    return set(a) == set(b) and all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a)


def _fast_and_blind(net) -> list:
    """Full speed, and TURN CHOICES deaf to SAFE PATH: the vehicle hits things (seed 0, hard, at tick 272)."""
    into = [link for link in net.links
            if link.target.startswith("turn_choices") and link.source.startswith("safe_path")]
    return [edits.PatchUnit(unit="speed", output={"fn": "piecewise", "points": [[-1.0, 1.0], [1.0, 1.0]]}),
            *[edits.PatchLink(source=link.source, target=link.target, weight=0.0) for link in into]]


def test_a_tick_keeps_float64_poses_and_float32_unit_states(paper):
    rt = Runtime(paper, playing=False)
    live = rt.single_step(50)
    r = rt.recorder.get(50)
    assert r.nums.dtype == np.float64 and r.pose == live.pose
    assert r.units.dtype == np.float32 and r.units.shape == (2, len(live.unit_ids))
    assert np.array_equal(r.outputs, live.outputs.astype(np.float32))
    assert np.array_equal(r.activations, live.activations.astype(np.float32))
    snap = rt.recorded_snapshot(50)
    for name in ("revision", "time_s", "tick", "step", "pose", "velocity", "vmt", "metrics", "chosen_deg",
                 "speed_command", "unit_ids", "tags", "drivable", "seed", "scenario"):
        assert getattr(snap, name) == getattr(live, name), name
    assert snap.network is live.network and snap.terrain is live.terrain and snap.field_arrows is live.field_arrows
    assert np.array_equal(snap.outputs, live.outputs.astype(np.float32).astype(np.float64))
    t, a, o = rt.recorder.unit_series("speed", 0, 50, every=5)  # the inspector's plot of a recorded stretch
    k = live.unit_ids.index("speed")
    assert list(t) == [rt.recorder.get(tick).num("time_s") for tick in range(0, 51, 5)]
    assert (a[-1], o[-1]) == (r.activations[k], r.outputs[k])


def test_going_back_across_contacts_repeats_them_bit_for_bit(paper):
    rt = Runtime(paper, seed=0, difficulty="hard", playing=False)
    rt.apply(_fast_and_blind(paper))
    rt.single_step(320)
    collisions = [m["tick"] for m in rt.recording()["marks"] if m["kind"] == "collision"]
    assert collisions and collisions[0] < 300
    first = _records(rt, 0, 320)
    end = rt.snapshot()
    # Before the first contact, in contact, and in contact after a keyframe taken in contact.
    for back in (collisions[0] - 5, collisions[0] + 1, collisions[0] + 15):
        rt.rewind(back)
        assert rt.snapshot().tick == back and not rt.snapshot().playing
        rt.single_step(320 - back)
        assert _same(first, _records(rt, 0, 320)), back
        again = rt.snapshot()
        assert again.pose == end.pose and again.velocity == end.velocity and again.metrics == end.metrics
        assert np.array_equal(again.outputs, end.outputs) and np.array_equal(again.activations, end.activations)
        assert [m["tick"] for m in rt.recording()["marks"] if m["kind"] == "collision"] == collisions


def test_keyframes_every_10_ticks_as_a_few_numbers_and_near_a_contact_every_50th_as_a_pymunk_copy(paper):
    rt = Runtime(paper, seed=0, difficulty="hard", playing=False)
    rt.apply(_fast_and_blind(paper))  # the edit's keyframe at tick 0; then the schedule
    rt.single_step(320)
    rec = rt.recorder.recording
    assert rec is not None
    # The world's state: a few numbers, or near a contact also pymunk's copy of the space.
    kinds = {kf.tick: "copy" if kf.env.world.contacts is not None else "numbers" for kf in rec.keyframes}
    assert all(t % 10 == 0 for t in kinds) and {"numbers", "copy"} <= set(kinds.values())
    assert all(t % 50 == 0 for t, k in kinds.items() if k == "copy" and t)  # near a contact: the coarse schedule
    far = [t for t, k in kinds.items() if k == "numbers"]
    assert len(far) > 10 and all(t % 10 == 0 for t in far)
    missing = [t for t in range(10, 321, 10) if t not in kinds]  # skipped near a contact
    assert missing and all(t % 50 for t in missing)


def test_going_back_across_an_edit(paper):
    rt = Runtime(paper, seed=0, difficulty="hard", playing=False)
    rt.single_step(150)
    rt.apply(_fast_and_blind(paper))  # revision 1 from tick 151 on
    rt.single_step(150)
    first = _records(rt, 0, 300)
    assert rt.recorded_tick(150)["revision"] == 0 and rt.recorded_tick(151)["revision"] == 1
    rt.rewind(200)  # after the edit: the same network, the same ticks
    rt.single_step(100)
    assert _same(first, _records(rt, 0, 300))
    rt.rewind(100)  # before it: the edited network runs from tick 100 on, and the run diverges
    rt.single_step(200)
    second = _records(rt, 0, 300)
    assert np.array_equal(second["x"][:101], first["x"][:101])
    assert not np.array_equal(second["x"][101:151], first["x"][101:151])
    assert rt.recorded_tick(100)["revision"] == 0 and rt.recorded_tick(101)["revision"] == 1


def test_the_horizon_drops_the_oldest_ticks_and_what_is_left_replays(paper):
    rt = Runtime(paper, playing=False, record_minutes=0.05)  # 60 ticks; a keyframe every 30
    rt.single_step(150)
    info = rt.recording()
    start = info["first_tick"]
    assert info["last_tick"] == 150 and 150 - 60 - 30 <= start <= 90  # dropped a keyframe's interval at a time
    assert all(m["tick"] >= start for m in info["marks"])
    with pytest.raises(RecordingError, match="not recorded"):
        rt.recorded_tick(start - 1)
    first = _records(rt, start, 150)
    size = info["bytes"]
    rt.rewind(start)  # the oldest tick kept can be gone back to
    rt.single_step(150 - start)
    assert _same(first, _records(rt, start, 150))
    rt.single_step(150)
    assert rt.recording()["bytes"] < 1.5 * size  # bounded: the ring and at most two keyframes more
    with pytest.raises(RecordingError):
        rt.rewind(10)


def test_the_steps_of_a_tick_end_in_its_record_and_show_tags_moving(paper):
    rt = Runtime(paper, playing=False)
    rt.single_step(30)
    vmt_ticks = [m["tick"] for m in rt.recording()["marks"] if m["kind"] == "vmt"]
    assert vmt_ticks == [0, 10, 20, 30]
    tick = vmt_ticks[1] + 1  # acts on the VMT taken at the end of tick 10
    steps = rt.recorder.steps(tick)
    r = rt.recorder.get(tick)
    assert [k for k, *_ in steps] == list(range(len(steps))) and len(steps) - 1 == r.steps
    assert np.array_equal(steps[-1][2], r.outputs) and np.array_equal(steps[-1][1], r.activations)
    assert any(u.startswith("length.") for u in steps[0][3])  # step 0: the inputs set emit their tags
    assert any(u.startswith("safe_trajectory.") for _, _, _, tags in steps for u in tags)
    assert not steps[-1][3]  # settled: nothing in flight
    view = rt.recorded_snapshot(tick, step=1)
    assert view.tick == tick and view.pose == rt.recorder.get(tick - 1).pose  # the network ran before the drive
    assert view.tags == steps[1][3]
    with pytest.raises(RecordingError):
        rt.recorded_snapshot(tick, step=len(steps))


def test_marks_and_a_reset(paper):
    rt = Runtime(paper, playing=False)
    rt.single_step(5)
    rt.apply(edits.SetEnabled(behavior="pursue_goal", enabled=False))
    rt.single_step(5)
    rt.undo()
    rt.redo()
    rt.mark("clamp", "speed held at 0.2")
    kept = len(rt.recorder.recording.keyframes)
    rt.single_step(1)
    assert len(rt.recorder.recording.keyframes) == kept + 1  # a state-changing mark: a keyframe before the tick
    kinds = [(m["tick"], m["kind"]) for m in rt.recording()["marks"] if m["kind"] != "vmt"]
    assert kinds == [(5, "edit"), (10, "undo"), (10, "redo"), (10, "clamp")]
    assert re.fullmatch(r"VMT 1: \d+ of 15 blocked", rt.recording()["marks"][0]["text"])
    rt.reset(seed=3)
    info = rt.recording()
    assert (info["first_tick"], info["last_tick"]) == (0, 0) and [m["kind"] for m in info["marks"]] == ["vmt"]


def test_the_export_has_the_layout_and_values_of_run_trace(paper, tmp_path):
    out = tmp_path / "trace.npz"
    assert cli_main(["run", "--seed", "0", "--max-time", "5", "--trace", str(out)]) == 0
    rt = Runtime(paper, seed=0, playing=False)
    rt.single_step(100)
    mine = _records(rt, 1, 100)
    with np.load(out) as z:
        trace = {k: z[k] for k in z.files}
    assert set(mine) == set(trace)
    assert list(mine["unit_ids"]) == list(trace["unit_ids"])
    for key in ("tick", "time_s", "x", "y", "heading_rad", "turn_cmd_deg", "speed_cmd_mps"):
        assert np.array_equal(mine[key], trace[key]), key
    assert np.array_equal(mine["vmt_new"][:-1], trace["vmt_new"][:-1])  # the episode's last tick takes no VMT
    assert np.array_equal(mine["outputs"], trace["outputs"].astype(np.float32))
    csv = rt.export_recording("csv", 1, 100).decode().splitlines()
    assert len(csv) == 101 and csv[0].split(",") == ["tick", "time_s", "x", "y", "heading_rad", "turn_cmd_deg",
                                                      "speed_cmd_mps", "vmt_new", *trace["unit_ids"]]
