"""The runtime's episode as the UI sees it: Play after the end runs again, the step count never goes back."""

from __future__ import annotations

from finegrain.model import Unit, load_network
from finegrain.resources import default_network
from finegrain.runtime import Runtime, edits


def _finish(rt: Runtime) -> None:
    for _ in range(400):  # open field, the paper network: the goal in well under 100 s of simulated time
        rt.single_step(25)
        if rt.snapshot().metrics["end"] != "running":
            return
    raise AssertionError("the episode did not end")


def test_play_after_the_end_starts_a_new_episode_of_the_same_seed():
    rt = Runtime(load_network(default_network()), seed=3, scenario="open", playing=False)
    _finish(rt)
    ended = rt.snapshot()
    assert ended.metrics["end"] == "goal" and not ended.playing
    rt.play()
    again = rt.snapshot()
    assert again.playing and again.seed == 3 and again.metrics["end"] == "running" and again.time_s == 0.0
    assert again.step == 0


def test_the_step_count_goes_on_across_edits():
    rt = Runtime(load_network(default_network()), scenario="open", playing=False)
    rt.single_step(5)
    before = rt.snapshot().step
    assert before > 0
    rt.apply(edits.AddUnit(unit=Unit(id="probe")))
    assert rt.snapshot().step == before  # the new engine counts from 0: the episode's count does not
    rt.single_step(1)
    assert rt.snapshot().step > before
    rt.settings(arbitration="priority")
    assert rt.snapshot().step > before
    rt.reset()
    assert rt.snapshot().step == 0
