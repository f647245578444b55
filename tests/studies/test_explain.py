"""The decision view's numbers, on the paper network in a real runtime: votes add up, the winner is CHOSEN TURN's,
and the counterfactual without PURSUE GOAL is what level 1 alone chooses; clamps act and release."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from finegrain.engine import Engine, compile_network
from finegrain.model import load_network, network_to_data, validate_network
from finegrain.runtime import Runtime, explain, function_text, update_state

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"
RANGE_M = 20.0


def _level1_choice(net, vmt: dict) -> float:
    """What level 1 alone (PURSUE GOAL switched off) chooses from the VMT that the decision was made on:
    an engine of its own, fed that VMT with MOVEMENT 0 (as on the tick a VMT arrives), settled."""
    data = network_to_data(net)
    for b in data["behaviors"]:
        if b["id"] == "pursue_goal":
            b["enabled"] = False
    level1 = validate_network(data)
    e = Engine(compile_network(level1))
    e.set_inputs({f"length.{k}": d / RANGE_M for k, d in enumerate(vmt["distance_m"])}
                 | {f"obstacle.{k}": float(b) for k, b in enumerate(vmt["blocked"])} | {"movement": 0.0})
    e.settle()
    chosen = [e.output(f"chosen_turn.{k}") for k in range(len(vmt["distance_m"]))]
    return float(net.meta["headings_deg"][int(np.argmax(chosen))])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_votes_add_up_the_winner_is_chosen_turn_and_without_pursue_goal_is_level_1(seed):
    net = load_network(PAPER)
    rt = Runtime(net, seed=seed, playing=False)
    decided_on = None  # the VMT of the last update of TURN CHOICES
    for _ in range(20):
        snap = rt.single_step()
        out = rt.explain(snap.tick)
        assert out["tick"] == snap.tick and out["group"] == "turn_choices"
        index = {u: i for i, u in enumerate(snap.unit_ids)}
        for h in out["headings"]:
            a = snap.activations[index[h["unit"]]]
            assert abs(sum(h["votes"].values()) - h["total"]) < 1e-12
            # The votes add up to the activation before clipping: A is their sum clipped to [-1, 1].
            assert abs(float(np.clip(h["total"], -1.0, 1.0)) - a) < 1e-9, (snap.tick, h)
            assert set(h["votes"]) == {"trajectory_selection", "pursue_goal"}
        winners = [h for h in out["headings"] if h["winner"]]
        chosen_at_1 = [k for k in range(15) if snap.activations[index[f"chosen_turn.{k}"]] == 1.0]
        assert len(winners) == 1 and chosen_at_1 == [int(winners[0]["unit"].split(".")[1])]
        assert winners[0]["heading_deg"] == snap.chosen_deg == out["winner"]["heading_deg"]
        assert out["margin"] == pytest.approx(out["winner"]["total"] - out["runner_up"]["total"])
        assert out["margin"] >= 0
        tc = index["turn_choices.7"]
        if snap.updated_tick[tc] == snap.tick:
            decided_on = snap.vmt
        assert decided_on is not None  # the first VMT is taken at reset and used at tick 1
        assert out["without"]["pursue_goal"] == _level1_choice(net, decided_on)


def test_speed_is_traced_to_what_drove_it():
    rt = Runtime(load_network(PAPER), seed=0, playing=False)
    rt.single_step(15)
    speed = rt.explain()["speed"]
    chain = [c["unit"] for c in speed["chain"]]
    # SPEED is the smallest of SAFE SPEED, TURN SPEED and AHEAD SPEED: the chain follows the smallest.
    assert chain[0] == "speed" and chain[1] in ("safe_speed", "turn_speed", "ahead_speed")
    assert chain[-1].startswith(("length.", "obstacle.", "movement", "chosen_turn."))
    assert speed["total"] == pytest.approx(speed["activation"])  # min of its inputs, inside [-1, 1] here


def test_explain_takes_a_state_not_the_runtime_and_a_recorded_tick_is_explained_as_it_was():
    rt = Runtime(load_network(PAPER), seed=0, playing=False)
    snap = rt.single_step(3)
    assert explain(snap) == rt.explain(3)
    rt.single_step(4)
    assert rt.explain(3) == explain(snap)  # re-derived from the recording
    drawn, live = explain(rt.recorded_snapshot(3)), explain(snap)  # what the UI draws while scrubbing
    keep = ("votes", "total", "winner", "updated_step", "updated_tick", "clamped")
    assert [{k: h[k] for k in keep} for h in drawn["headings"]] == [{k: h[k] for k in keep} for h in live["headings"]]
    assert (drawn["winner"], drawn["margin"], drawn["without"]) == (live["winner"], live["margin"], live["without"])
    with pytest.raises(LookupError, match=r"tick 8 is not recorded \(the recording holds ticks 0 to 7\)"):
        rt.explain(8)


def test_a_gated_unit_says_it_holds_since_when_and_what_it_waits_for():
    rt = Runtime(load_network(PAPER), seed=0, playing=False)
    snap = rt.single_step(1)
    assert update_state(snap, "turn_choices.7").startswith("updated this tick, at step")
    snap = rt.single_step(3)
    text = update_state(snap, "turn_choices.7")
    assert text.startswith("holding since step") and ", tick 1;" in text and "waiting for length or obstacle" in text
    assert update_state(snap, "safe_path.7").startswith("updates every step")
    units = {u.id: u for u in snap.network.units}
    assert function_text(units["safe_speed"]) == "piecewise((-1, 0) (0.05, 0) (0.0501, 0.15) (0.6, 1) (1, 1))"
    assert function_text(units["turn_choices.7"]) == "identity"


def test_clamping_obstacle_on_the_heading_taken_turns_away_within_one_vmt_and_release_restores_the_stream():
    rt = Runtime(load_network(PAPER), seed=0, playing=False)
    snap = rt.single_step(25)
    k = [h for h in rt.explain()["headings"] if h["winner"]][0]["unit"].split(".")[1]
    taken = snap.chosen_deg
    before = float(snap.outputs[snap.unit_ids.index(f"obstacle.{k}")])
    rt.clamp(f"obstacle.{k}", 1.0)
    assert rt.snapshot().clamps == {f"obstacle.{k}": 1.0}
    turned = None
    for _ in range(11):  # one VMT period and the tick that takes it up
        snap = rt.single_step()
        if snap.chosen_deg != taken:
            turned = snap.tick
            break
    assert turned is not None, f"still choosing {taken} deg with obstacle.{k} clamped to 1"
    i = snap.unit_ids.index(f"obstacle.{k}")
    assert snap.outputs[i] == 1.0
    rt.release(f"obstacle.{k}")
    snap = rt.snapshot()
    assert snap.clamps == {} and snap.outputs[i] == before  # no VMT came since the clamp: the stream's value
    for _ in range(12):  # the next VMT the network takes up sets it from the stream
        snap = rt.single_step()
        if snap.updated_tick[snap.unit_ids.index("turn_choices.7")] == snap.tick:
            break
    assert snap.outputs[i] == float(snap.vmt["blocked"][int(k)])


def test_a_clamp_survives_a_recompile_and_a_reset_and_leaves_the_file_alone():
    from finegrain.runtime import edits

    rt = Runtime(load_network(PAPER), seed=0, playing=False)
    rt.clamp("safe_path.3", -0.5)
    rt.apply(edits.PatchLink(source="safe_path.3", target="turn_choices.3", weight=0.5))
    snap = rt.single_step(2)
    assert snap.clamps == {"safe_path.3": -0.5} and snap.outputs[snap.unit_ids.index("safe_path.3")] == -0.5
    rt.reset(seed=1)
    snap = rt.single_step(1)
    assert snap.outputs[snap.unit_ids.index("safe_path.3")] == -0.5
    data, _ = rt.export()
    assert "clamp" not in str(data)
    with pytest.raises(ValueError, match="from -1 to 1"):
        rt.clamp("speed", 2.0)
    with pytest.raises(LookupError, match="not clamped"):
        rt.release("speed")


def test_going_back_before_a_clamp_restores_the_clamps_as_they_were():
    rt = Runtime(load_network(PAPER), seed=0, playing=False)
    rt.single_step(20)
    before = [rt.recorder.get(t).outputs.copy() for t in range(16, 21)]
    rt.clamp("obstacle.5", 1.0)
    rt.single_step(10)
    assert "clamp" in {m["kind"] for m in rt.recording()["marks"]}
    rt.rewind(25)  # after the clamp: held
    assert rt.snapshot().clamps == {"obstacle.5": 1.0} and rt.explain(25) == rt.explain()
    rt.rewind(15)  # before it: not held, and the run on from there repeats the ticks before the clamp
    assert rt.snapshot().clamps == {} and rt.explain(15) == rt.explain()
    rt.single_step(5)
    assert all(np.array_equal(rt.recorder.get(t).outputs, o) for t, o in zip(range(16, 21), before, strict=True))
