"""``Runtime.choices()``: what the UI offers is exactly what the runtime accepts."""

from __future__ import annotations

import dataclasses

import pytest

from finegrain.model import load_network
from finegrain.resources import default_network
from finegrain.runtime import RunChoices, Runtime, SettingsError


@pytest.fixture(scope="module")
def runtime():
    rt = Runtime(load_network(default_network()), playing=False)  # not started: commands run in this thread
    yield rt
    rt.stop()


def test_every_choice_is_accepted_and_the_speed_range_is_the_limit(runtime):
    choices = runtime.choices()
    assert isinstance(choices, RunChoices)
    assert "random" in choices.scenarios and "default" in choices.difficulties
    assert choices.arbitrations == ("fusion", "priority")
    for scenario in choices.scenarios:
        runtime.reset(seed=1, scenario=scenario)
        assert runtime.snapshot().scenario == scenario
    for difficulty in choices.difficulties:
        runtime.reset(difficulty=difficulty)
        assert runtime.snapshot().difficulty == difficulty
    for arbitration in choices.arbitrations:
        assert runtime.settings(arbitration=arbitration)["arbitration"] == arbitration
    low, high = choices.speed_factor_range
    for speed in (low, high):
        assert runtime.settings(speed_factor=speed)["speed_factor"] == speed
    for speed in (low / 2, high * 2):
        with pytest.raises(SettingsError, match="speed_factor"):
            runtime.settings(speed_factor=speed)
    with pytest.raises(SettingsError, match="scenario"):
        runtime.reset(scenario="not " + choices.scenarios[0])


def test_the_choices_are_read_only(runtime):
    choices = runtime.choices()
    with pytest.raises(dataclasses.FrozenInstanceError):
        choices.scenarios = ()  # type: ignore[misc]
    assert all(isinstance(v, tuple) for v in dataclasses.astuple(choices))


def test_the_state_names_the_engine_backend_in_use():
    from finegrain.engine import Engine
    from finegrain.model import load_network
    from finegrain.resources import default_network
    from finegrain.runtime import Runtime

    rt = Runtime(load_network(default_network()), playing=False)
    state = rt.snapshot().as_dict()
    # The live runtime runs the compiled kernel (explanations, clamps and breakpoints on it) unless told otherwise.
    assert state["engine_backend"] == "compiled"
    assert Engine(rt.snapshot().network, backend="numpy").backend == "numpy"
