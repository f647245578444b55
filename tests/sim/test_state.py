"""State that says what it is: each stateful class's ``state()`` is an immutable value, every attribute is in
it or declared (``STATIC``, ``DERIVED``), and ``restore(state)`` (or ``from_state``) runs on bit for bit as the
object the state was taken of: away from obstacles, in contact, with faults, noise and a learning map, on
both engine backends."""

from __future__ import annotations

import dataclasses
import gc

import numpy as np
import pytest

from finegrain.build.random_network import random_network
from finegrain.engine import Engine, EngineError, compile_network
from finegrain.model import load_network
from finegrain.resources import default_network
from finegrain.sim.controller import NetworkController, network_episode
from finegrain.sim.env import VehicleEnv
from finegrain.sim.episode import EpisodeSettings
from finegrain.sim.faults import FaultInjector, Faults
from finegrain.sim.state import undeclared

FAULTS = Faults(stuck=[3], dead_clear=[7], range_noise_m=0.3, dropout=0.2, vmt_delay_ticks=3, turn_bias_deg_s=2.0)


@pytest.fixture(scope="module")
def paper():
    return load_network(default_network())


def _episode(paper, backend: str, ticks: int, **settings):
    """The paper network driving seed 0 with faults, VMT noise and dropout, MOVEMENT clamped (the learning map by
    default)."""
    env, ctl = network_episode(paper, EpisodeSettings(vmt_noise=0.2, vmt_dropout=0.1, **settings),
                               engine_backend=backend)
    obs, _ = env.reset(seed=0)
    env.set_faults(FAULTS)
    ctl.engine.clamp(ctl.compiled.index["movement"], 0.2)  # a clamped input: its stream's value is kept too
    for _ in range(ticks):
        obs = env.step(ctl.act(obs))[0]
    return env, ctl, obs


def _run(env: VehicleEnv, ctl: NetworkController, obs: dict, ticks: int) -> list:
    """What each tick gives: pose, velocity, action, reward, info, observation, the units' state and tags, and
    what explains them (each unit's last update and what it read)."""
    out = []
    for _ in range(ticks):
        action = ctl.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        e = ctl.engine
        out.append((env.pose, env.velocity, action.tolist(), reward, info, {k: np.asarray(v).tolist()
                    for k, v in obs.items()}, e.activations.tolist(), e.outputs.tolist(), e.tags(),
                    ctl.updated_tick.tolist(), e.updated_at.tolist(), e.last_contributions().tolist(),
                    ctl.episode_metrics()))
        if terminated or truncated:
            break
    return out


def _obs_copy(obs: dict) -> dict:
    return {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in obs.items()}


@pytest.mark.parametrize("backend", ["numpy", "compiled"])
def test_every_attribute_is_in_the_state_or_declared(paper, backend):
    env, ctl, _ = _episode(paper, backend, 60)
    assert env.planner_map is not None and env.world is not None
    injector = FaultInjector(FAULTS)
    injector.send(3, "a reading")
    for obj in (env, env.world, env.planner_map, injector, ctl, ctl.engine):
        missing = undeclared(obj, obj.state())
        assert not missing, (f"{type(obj).__name__}: attribute(s) {', '.join(missing)} neither in "
                             f"{type(obj.state()).__name__} nor declared in STATIC or DERIVED")
    env.world.wheel_slip = 0.0  # a new attribute nobody declared: the check names it
    assert undeclared(env.world, env.world.state()) == ["wheel_slip"]


def test_a_state_is_an_immutable_value(paper):
    env, ctl, obs = _episode(paper, "compiled", 40)
    e, c = env.state(), ctl.state()
    for state in (e, e.world, e.injector, e.map, e.np_random, c, c.engine):
        with pytest.raises(dataclasses.FrozenInstanceError):
            state.tick = 0  # type: ignore[misc]
    arrays = [e.length, e.blocked, e.map.grid.bits, c.updated_tick, c.last_action,
              *[v for v in vars(c.engine).values() if isinstance(v, np.ndarray)]]
    assert len(arrays) > 10 and not any(a.flags.writeable for a in arrays)
    with pytest.raises(TypeError):
        e.np_random.state["state"] = {}  # type: ignore[index]
    kept = [a.copy() for a in arrays]
    _run(env, ctl, obs, 40)  # the run goes on: what was taken stays as it was
    assert all(np.array_equal(a, b) for a, b in zip(arrays, kept, strict=True))
    field = env.field
    assert field is not None
    for a in (field.cost_field, field.grid.blocked, *[v for v in vars(field).values() if isinstance(v, np.ndarray)]):
        assert not a.flags.writeable  # a gradient field is an immutable value: states share it


@pytest.mark.parametrize("backend", ["numpy", "compiled"])
def test_restore_and_from_state_run_on_bit_for_bit(paper, backend):
    env, ctl, obs = _episode(paper, backend, 40)
    e = env.state()
    while not e.injector.transit:  # taken while a (delayed) VMT is on its way
        obs = env.step(ctl.act(obs))[0]
        e = env.state()
    c, kept_obs = ctl.state(), _obs_copy(obs)
    assert e.map is not None and e.map.learned_cells and e.injector.stuck and e.tick < 100
    now = _explained(ctl)
    first = _run(env, ctl, obs, 150)
    assert len(first) == 150
    again = NetworkController.from_state(c, paper, ctl.compiled)
    built = VehicleEnv.from_state(e)
    assert _explained(again) == now  # what explains the state is part of it
    assert _run(built, again, _obs_copy(kept_obs), 150) == first
    env.restore(e)  # in place, on the objects that ran on
    ctl.restore(c)
    assert _explained(ctl) == now
    assert _run(env, ctl, _obs_copy(kept_obs), 150) == first


def _explained(ctl: NetworkController) -> tuple:
    e = ctl.engine
    return (e.last_contributions().tolist(), e.updated_at.tolist(), ctl.updated_tick.tolist(), e.clamps,
            [e.arrived_tags(i) for i in range(e.compiled.n_units)], e.tags())


def test_in_contact_the_world_and_every_restore_of_its_state_step_alike():
    """Straight at a wall at full speed: states taken away from it, against it and pushing; the env the state
    was taken of and an env built from the state run on alike (near a contact the state keeps pymunk's copy)."""
    env = VehicleEnv(EpisodeSettings(scenario="wall_ahead", pursue_goal=False), headings_deg=(-20.0, 0.0, 20.0))
    env.reset(seed=0)
    kinds = set()
    for _ in range(20):
        state = env.state()
        kinds.add(state.world.contacts is not None)
        built = VehicleEnv.from_state(state)
        for _ in range(15):
            a, b = env.step([0.0, 1.0]), built.step([0.0, 1.0])
            assert (env.pose, env.velocity, a[1], a[4]) == (built.pose, built.velocity, b[1], b[4])
    assert kinds == {False, True} and env.metrics.collisions > 0


def test_a_state_of_another_network_is_refused_by_name(paper):
    other = Engine(compile_network(random_network(400, 2000, seed=1)))
    engine = Engine(compile_network(paper))
    before = engine.state()
    with pytest.raises(EngineError, match=rf"Engine\.restore: the state is of {other.compiled.n_units} units"):
        engine.restore(other.state())
    assert all(np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b
               for a, b in zip(vars(before).values(), vars(engine.state()).values(), strict=True))  # nothing changed


def test_the_planner_map_shares_its_packed_grid_while_it_learns_nothing_and_plans_a_dropped_field_again(paper):
    env, ctl, obs = _episode(paper, "compiled", 30, map="learn")
    m = env.planner_map
    assert m is not None
    a, b = m.state(), m.state()
    assert a.grid is b.grid and np.array_equal(a.grid.unpack().blocked, m.grid.blocked)
    assert a.gradient_field(env.terrain) is env.field  # held by the env: given as it is
    planned = [env.field.cost_field.copy(), *[v.copy() for v in vars(env.field).values() if isinstance(v, np.ndarray)]]
    cells, recomputes = m.learned_cells, m.recomputes
    while m.learned_cells == cells or m.recomputes == recomputes:
        obs = env.step(ctl.act(obs))[0]
    assert m.state().grid is not a.grid
    gc.collect()
    assert a.field() is None  # nobody holds the old field: the state did not keep it alive
    again = a.gradient_field(env.terrain)
    assert all(np.array_equal(x, y) for x, y in zip(planned, [again.cost_field, *[
        v for v in vars(again).values() if isinstance(v, np.ndarray)]], strict=True))
