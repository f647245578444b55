"""Each breakpoint kind pauses the run at the tick its condition first holds, found from a reference run of the
same episode without breakpoints, and never pauses a run in which its condition does not hold."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pydantic import TypeAdapter

from finegrain.model import load_network
from finegrain.runtime import Breakpoint, Faults, Runtime, explain

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"
ALL_BLOCKED = {"dead_blocked": list(range(15))}
ALL_CLEAR = {"dead_clear": list(range(15))}
_bp = TypeAdapter(Breakpoint).validate_python


def _runtime(scenario: str, faults: dict | None, seed: int = 0) -> Runtime:
    rt = Runtime(load_network(PAPER), seed=seed, scenario=scenario, playing=False)
    if faults:  # from the episode's start: the first VMT is taken at reset
        rt.set_sim_faults(Faults(**faults))
        rt.reset(seed)
    return rt


def _reference(scenario: str, faults: dict | None, ticks: int) -> list:
    """The snapshots of ticks 0 (before the first) to ``ticks`` of the episode, without breakpoints."""
    rt = _runtime(scenario, faults)
    return [rt.snapshot()] + [rt.single_step() for _ in range(ticks)]


def _paused(bp: dict, scenario: str, faults: dict | None, ticks: int):
    rt = _runtime(scenario, faults)
    bp_id = rt.add_breakpoint(_bp(bp))
    snap = rt.single_step(ticks)
    assert snap.breakpoints == ({"id": bp_id, **_bp(bp).model_dump()},)
    if snap.paused_by is not None:
        assert snap.paused_by["id"] == bp_id and snap.paused_by["kind"] == bp["kind"]
        assert snap.paused_by["tick"] == snap.tick and not snap.playing and snap.paused_by["text"]
        assert rt.snapshot().as_dict()["paused_by"] == snap.paused_by
    return snap.tick if snap.paused_by else None


def _first(snaps, condition) -> int | None:
    """The first tick t >= 1 at which ``condition(before, after)`` holds."""
    return next((t for t in range(1, len(snaps)) if condition(snaps[t - 1], snaps[t])), None)


def _out(uid):
    return lambda s: float(s.outputs[s.unit_ids.index(uid)])


def _forward_speed(s) -> float:
    return s.velocity[0] * math.cos(s.pose[2]) + s.velocity[1] * math.sin(s.pose[2])


def _stood(seconds):
    def holds(snaps, t):
        still = [abs(_forward_speed(s)) < 0.05 for s in snaps[: t + 1]]
        if not still[t]:
            return False
        start = t
        while start > 0 and still[start - 1]:
            start -= 1
        return snaps[t].time_s - snaps[start].time_s >= seconds - 1e-9
    return holds


def _decisions(snaps, behavior):
    """Ticks at which TURN CHOICES updated and ``behavior``'s votes chose the winner."""
    out = []
    for t, s in enumerate(snaps[1:], 1):
        if s.updated_tick[s.unit_ids.index("turn_choices.7")] == s.tick:
            e = explain(s)
            if e["without"].get(behavior, e["winner"]["heading_deg"]) != e["winner"]["heading_deg"]:
                out.append(t)
    return out


T = 200


@pytest.fixture(scope="module")
def seed0():
    return _reference("random", None, T)


def test_turn_changes(seed0):
    want = _first(seed0, lambda a, b: a.chosen_deg != b.chosen_deg)
    assert want is not None
    assert _paused({"kind": "turn_changes"}, "random", None, T) == want


def test_unit_above_and_below_fire_on_the_crossing_and_never_beyond_the_range(seed0):
    speed = _out("speed")
    want = _first(seed0, lambda a, b: speed(a) <= 0.5 < speed(b))
    assert want is not None
    assert _paused({"kind": "unit_above", "unit": "speed", "value": 0.5}, "random", None, T) == want
    low = min(speed(s) for s in seed0[1:])
    sp = _out("safe_path.7")
    at = sorted({round(sp(s), 3) for s in seed0[1:]})[len(seed0) // 4]
    want = _first(seed0, lambda a, b: sp(a) >= at > sp(b))
    assert want is not None
    assert _paused({"kind": "unit_below", "unit": "safe_path.7", "value": at}, "random", None, T) == want
    assert _paused({"kind": "unit_above", "unit": "speed", "value": 1.0}, "random", None, T) is None
    assert _paused({"kind": "unit_below", "unit": "speed", "value": min(0.0, low)}, "random", None, T) is None


def test_tag_arrives():
    # length reaches TURN CHOICES with the first VMT, at tick 1; it never reaches FOLLOW GRADIENT
    assert _paused({"kind": "tag_arrives", "unit": "turn_choices.7", "tag": "length"}, "random", None, 20) == 1
    assert _paused({"kind": "tag_arrives", "unit": "follow_gradient.7", "tag": "length"}, "random", None, T) is None


def test_collision_with_every_ray_dead_as_clear_and_never_without_faults():
    snaps = _reference("hidden_wall", ALL_CLEAR, 400)
    want = _first(snaps, lambda a, b: b.metrics["collisions"] > a.metrics["collisions"])
    assert want is not None, "the blind vehicle did not hit the wall"
    assert _paused({"kind": "collision"}, "hidden_wall", ALL_CLEAR, 400) == want
    clean = _reference("hidden_wall", None, 400)
    assert clean[-1].metrics["collisions"] == 0
    assert _paused({"kind": "collision"}, "hidden_wall", None, 400) is None


def test_stopped_when_every_ray_reads_blocked_and_never_while_driving():
    snaps = _reference("open", ALL_BLOCKED, 60)
    want = next(t for t in range(1, len(snaps)) if _stood(1.0)(snaps, t))
    assert want == 20  # still from the start, 1 s at 20 Hz
    assert _paused({"kind": "stopped", "seconds": 1.0}, "open", ALL_BLOCKED, 60) == want
    clean = _reference("open", None, T)
    assert not any(_stood(1.0)(clean, t) for t in range(1, len(clean)))
    assert _paused({"kind": "stopped", "seconds": 1.0}, "open", None, T) is None


def test_behavior_flips(seed0):
    flips = _decisions(seed0, "pursue_goal")
    assert flips, "PURSUE GOAL never decided in this run"
    assert _paused({"kind": "behavior_flips", "behavior": "pursue_goal"}, "random", None, T) == flips[0]
    assert _decisions(seed0, "adjust_speed") == []  # ADJUST SPEED casts no vote into TURN CHOICES
    assert _paused({"kind": "behavior_flips", "behavior": "adjust_speed"}, "random", None, T) is None


def test_play_clears_paused_by_and_a_removed_breakpoint_no_longer_fires():
    rt = _runtime("random", None)
    bp_id = rt.add_breakpoint(_bp({"kind": "tag_arrives", "unit": "turn_choices.7", "tag": "length"}))
    assert rt.single_step(5).tick == 1
    rt.remove_breakpoint(bp_id)
    assert rt.single_step(20).tick == 21 and rt.breakpoints() == []
    rt.play()
    assert rt.snapshot().paused_by is None
    rt.pause()
    with pytest.raises(LookupError, match="no breakpoint has the id"):
        rt.remove_breakpoint(bp_id)


def _spinning_in_place(rt: Runtime) -> Runtime:
    """CHOSEN TURN held at the hardest left and SPEED at 0.03: the vehicle circles at 0.12 m/s, within 0.3 m."""
    for i in range(15):
        rt.clamp(f"chosen_turn.{i}", 1.0 if i == 14 else -1.0)
    rt.clamp("speed", 0.03)
    return rt


def test_stopped_fires_on_a_freeze_in_place_that_the_speed_never_shows():
    ref = _spinning_in_place(_runtime("open", None))
    snaps = [ref.snapshot()] + [ref.single_step() for _ in range(120)]
    assert min(_forward_speed(s) for s in snaps[3:]) > 0.1  # the old rule (below 0.05 m/s) never fires
    assert not any(_stood(5.0)(snaps, t) for t in range(1, len(snaps)))
    assert max(math.dist(s.pose[:2], snaps[0].pose[:2]) for s in snaps) < 0.3
    rt = _spinning_in_place(_runtime("open", None))
    bp_id = rt.add_breakpoint(_bp({"kind": "stopped", "seconds": 5.0}))
    snap = rt.single_step(400)
    assert snap.paused_by is not None and snap.paused_by["id"] == bp_id and snap.tick == 100  # 5 s at 20 Hz
    assert "stood still (within 0.3 m) for 5.00 s" in snap.paused_by["text"]
    assert rt.single_step(400).tick == 500  # once per standstill: the 400 ticks ran
    end = rt.single_step(400)  # the stuck rule's 40 s: reported as a standstill, with its length
    assert (end.metrics["end"], end.metrics["stuck_reason"]) == ("stuck", "standstill")
    assert end.metrics["longest_standstill_s"] == end.metrics["time_s"] == 40.0 and end.metrics["failure_tick"] == 0
