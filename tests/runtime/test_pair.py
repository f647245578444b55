"""The live A/B pair in a real runtime: B in lock-step from the same seed and start, its parting equal to the
headless ``compare``'s, time travel on both, and a new episode closing it."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from finegrain.model import load_network
from finegrain.runtime import Runtime, SettingsError
from finegrain.sim.episode import EpisodeSettings
from finegrain.studies.compare import compare, level_off

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"
KEYS = ("first_command_difference", "first_pose_difference", "flipped_by", "flipped_share", "carried_signal",
        "silent")


def _headless(report: dict) -> dict:
    out = {k: report[k] for k in KEYS}
    if out["first_command_difference"]:
        out["first_command_difference"] = {k: v for k, v in out["first_command_difference"].items()
                                           if k != "recorded_tick"}
    return out


def _run_until_parted(rt: Runtime, ticks: int = 600) -> dict:
    for _ in range(ticks // 20):
        rt.single_step(20)
        info = rt.ab()
        if info["first_pose_difference"] is not None:
            return info
    return rt.ab()


@pytest.fixture(scope="module")
def paper():
    return load_network(PAPER)


@pytest.mark.slow
@pytest.mark.parametrize(("level", "arbitration"), [(2, None), (None, "priority")])
def test_the_live_pair_parts_where_the_headless_comparison_does(paper, level, arbitration):
    rt = Runtime(paper, seed=3, playing=False)
    info = rt.open_ab(level_off=level, arbitration_b=arbitration)
    assert info["kind"] == ("level_off" if level else "arbitration")
    assert info["first_command_difference"] is None and rt.snapshot().tick == 0
    live = _run_until_parted(rt)
    b = level_off(paper, level) if level else paper
    headless = compare(paper, b, 3, EpisodeSettings(), arbitration_b=arbitration)
    assert _headless(live) == _headless(headless)
    assert live["decision_a"]["winner"] == headless["decision_a"]["winner"]
    assert live["decision_b"]["winner"] == headless["decision_b"]["winner"]
    assert live["diff"] == headless["diff"]
    # B's vehicle is where a headless run of B alone is, tick for tick.
    side = rt.ab_side(rt.snapshot().tick)
    settings = replace(EpisodeSettings(), arbitration=arbitration or "fusion", max_time=float("inf"))
    from finegrain.sim.controller import network_episode

    env, ctl = network_episode(b, settings, engine_backend="numpy")
    obs, _ = env.reset(seed=3)
    ctl.reset()
    for _ in range(side.tick):
        obs = env.step(ctl.act(obs))[0]
    assert side.pose == env.pose
    assert len(side.trail_x) == side.tick + 1


def test_going_back_goes_back_in_both_and_the_run_repeats(paper):
    rt = Runtime(paper, seed=5, playing=False)
    rt.open_ab(level_off=2)
    rt.single_step(60)
    pose_b = rt.ab_side(60).pose
    first = rt.ab()
    rt.rewind(10)
    assert rt.ab_side(10).tick == 10 and rt.ab()["b_last_tick"] == 10
    rt.single_step(50)
    assert rt.ab_side(60).pose == pose_b
    assert _headless(rt.ab()) == _headless(first)


def test_an_edit_changes_a_only_and_a_new_episode_closes_the_pair(paper):
    rt = Runtime(paper, seed=2, playing=False)
    rt.open_ab()  # B: the running network under the same arbitration, until A is edited
    rt.single_step(40)
    assert rt.ab()["first_command_difference"] is None and rt.ab()["diff"]["empty"]
    from finegrain.runtime import edits

    gradient = [lk for lk in paper.links if lk.source.startswith("follow_gradient")]
    rt.apply([edits.PatchLink(source=lk.source, target=lk.target, weight=-lk.weight) for lk in gradient])
    info = _run_until_parted(rt, 400)
    assert info["first_command_difference"]["tick"] >= 40
    assert sorted(c["id"] for c in info["diff"]["links"]["changed"]) == sorted(
        f"{lk.source} -> {lk.target}" for lk in gradient)
    assert info["carried_signal"]  # the reversed pull toward the goal carried signal when they parted
    rt.reset()
    assert rt.ab() is None


def test_bad_a_b_settings_change_nothing(paper):
    rt = Runtime(paper, seed=2, playing=False)
    rt.single_step(5)
    with pytest.raises(ValueError, match="no behavior of level 9"):
        rt.open_ab(level_off=9)
    with pytest.raises(SettingsError, match="arbitration"):
        rt.open_ab(arbitration_b="vote")
    assert rt.ab() is None and rt.snapshot().tick == 5


def test_a_rewind_keeps_the_future_as_a_branch_and_their_a_b_parts_after_the_fork(paper):
    from finegrain.runtime import edits

    rt = Runtime(paper, seed=2, playing=False)
    rt.single_step(120)
    original = [rt.recorded_tick(t)["pose"] for t in range(121)]
    rt.rewind(40)
    assert rt.branch_list() == [{"name": "branch 1", "fork_tick": 40, "last_tick": 120}]
    gradient = [lk for lk in paper.links if lk.source.startswith("follow_gradient")]
    rt.apply([edits.PatchLink(source=lk.source, target=lk.target, weight=-lk.weight) for lk in gradient])
    rt.single_step(80)
    info = rt.open_branch_ab("branch 1")
    assert info["kind"] == "branch" and info["from_tick"] == 40
    assert info["first_command_difference"]["tick"] >= 40 and info["first_pose_difference"]["tick"] > 40
    assert len(info["diff"]["links"]["changed"]) == len(gradient)
    side = rt.ab_side(120)  # the branch's future is intact: its ticks are the original run's
    assert side.tick == 120 and list(side.pose) == original[120]
    assert [list(p) for p in zip(side.trail_x, side.trail_y, strict=True)] == [p[:2] for p in original[40:121]]
    with pytest.raises(SettingsError, match="no branch 'branch 9'"):
        rt.open_branch_ab("branch 9")
    rt.reset()
    assert rt.branch_list() == [] and rt.ab() is None
