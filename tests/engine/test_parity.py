"""The two backends are one engine: the compiled kernel exposes everything the numpy step exposes, equal.

On random networks (tags, back links, wta groups, products, gated units, a disabled behavior) and the shipped
ones, under input streams, steps, settles, clamps and releases: every read-out of ``Engine`` after every tick,
bit for bit (sums over more than a few links to 1e-12: numpy's reduceat adds long segments pairwise, the kernel
in file order), on every kernel path (sparse steps, full steps, threads). ``tests/reference.py``, written from the
spec alone, is the third opinion on the state while nothing is clamped. And every public member of ``Engine`` is
called on both backends: none answers what its step did not do.
"""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

from finegrain.build import random_network
from finegrain.build.random_network import random_network_data
from finegrain.engine import Engine, EngineError, compile_network
from finegrain.engine.engine import EngineState, UnitState
from finegrain.engine.kernel import KernelNetwork
from finegrain.model import load_network, validate_network
from finegrain.resources import networks_dir

from ..reference import Reference

SHIPPED = ("paper.json", "paper_level1.json", "paper_level3.json", "compromise.json")
# How the compiled engine steps: its default, every unit in every step, the pass on two threads.
KERNELS = ("default", "full", "threads")


def _compiled_engine(net, kernel: str, arbitration: str = "fusion") -> Engine:
    c = compile_network(net, arbitration=arbitration)
    if kernel == "full":
        c.kernel_cache["kernel"] = KernelNetwork(c, sparse=False)
    elif kernel == "threads":
        c.kernel_cache["kernel"] = KernelNetwork(c, threads=2, parallel_links=0)
    return Engine(c, backend="compiled")


def exposed(e: Engine) -> dict[str, object]:
    """Everything an engine shows of itself, by name."""
    n = e.compiled.n_units
    return {
        "activations": e.activations, "outputs": e.outputs, "emitting": e.emitting, "tags": e.tags(),
        "tags_of": [e.tags_of(i) for i in range(n)], "updated_at": e.updated_at,
        "last_contributions": e.last_contributions(), "arrived": [e.arrived_tags(i) for i in range(n)],
        "clamps": e.clamps, "steps": e.steps, "clipped_inputs": e.clipped_inputs,
        "arbitration": e.arbitration_state(), "export_state": e.export_state(),
        **{f"state.{f.name}": getattr(e.state(), f.name) for f in dataclasses.fields(EngineState)},
    }


def assert_same(numpy_engine: Engine, compiled_engine: Engine, where: str) -> None:
    want, got = exposed(numpy_engine), exposed(compiled_engine)
    for name, w in want.items():
        assert_alike(got[name], w, f"{where}: {name}")


def assert_alike(got: object, want: object, where: str) -> None:
    """Equal, numbers to the bit, except floats within 1e-12 (a long sum's order; numpy's SIMD tanh and libm's
    differ in the last bit of a third of their values)."""
    if isinstance(want, np.ndarray) and want.dtype.kind == "f":
        assert isinstance(got, np.ndarray) and got.shape == want.shape, where
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=where)
    elif isinstance(want, np.ndarray):
        assert isinstance(got, np.ndarray) and got.dtype == want.dtype and np.array_equal(got, want), where
    elif isinstance(want, float):
        assert isinstance(got, float) and abs(got - want) <= 1e-12, f"{where}: {got!r} != {want!r}"
    elif isinstance(want, dict):
        assert isinstance(got, dict) and list(got) == list(want), where
        for key, w in want.items():
            assert_alike(got[key], w, f"{where}.{key}")
    elif isinstance(want, (list, tuple)):
        assert type(got) is type(want) and len(got) == len(want), where
        for k, (g, w) in enumerate(zip(got, want, strict=True)):
            assert_alike(g, w, f"{where}[{k}]")
    elif dataclasses.is_dataclass(want):
        assert type(got) is type(want), where
        for f in dataclasses.fields(want):
            assert_alike(getattr(got, f.name), getattr(want, f.name), f"{where}.{f.name}")
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


def _follow_reference(ref: Reference, e: Engine, where: str) -> None:
    ids = e.compiled.unit_ids
    np.testing.assert_allclose(e.activations, [ref.A[i] for i in ids], rtol=0, atol=1e-9, err_msg=where)
    assert e.tags() == ref.emitting(), where


def _ticks(engines: list[Engine], rng: np.random.Generator, ticks: int, ref: Reference | None = None,
           clamps: bool = True) -> None:
    """Drive the engines alike: new values on a random share of the inputs (a few outside [-1, 1]), then a step,
    some steps or a settle; from a third of the way on, clamps on a compute unit and an input, released later;
    arrivals are cleared now and then. After each tick: every read-out equal."""
    c = engines[0].compiled
    inputs, compute = np.flatnonzero(c.is_input), np.flatnonzero(~c.is_input)
    for k in range(ticks):
        if clamps and k == ticks // 3:
            ref = None  # the reference has no clamps
            held = [int(rng.choice(compute)), int(rng.choice(inputs))]
            for e in engines:
                e.clamp(held[0], 0.25)
                e.clamp(held[1], -0.5)
        if clamps and k in (2 * ticks // 3, 5 * ticks // 6):
            for e in engines:
                e.release(held[1] if k == 2 * ticks // 3 else held[0])
                e.step()  # without new inputs: a released compute unit is computed again all the same
            for e in engines[1:]:
                assert_same(engines[0], e, f"released before tick {k}")
        idx = inputs[rng.random(inputs.size) < 0.4]
        vals = rng.uniform(-1.2, 1.2, idx.size)
        how, steps = k % 4, int(rng.integers(1, 4))
        before = engines[0].steps
        for e in engines:
            e.set_input_array(idx, vals)
            if how == 0:
                e.step()
            elif how == 1:
                e.step(steps)
            else:
                e.settle()
            if k % 5 == 4:
                e.clear_arrivals()
        for e in engines[1:]:
            assert_same(engines[0], e, f"tick {k}")
        if ref is not None:
            for i, v in zip(idx.tolist(), vals.tolist(), strict=True):
                ref.set_input(c.unit_ids[i], v)
            for _ in range(engines[0].steps - before):
                ref.step()
            _follow_reference(ref, engines[0], f"tick {k}")


# The fast tier checks two random networks and two shipped ones; the full run every one.
@pytest.mark.parametrize("seed", [pytest.param(s, marks=() if s < 2 else pytest.mark.slow) for s in range(6)])
def test_the_backends_agree_on_random_networks_on_every_read_out(seed):
    data = random_network_data(90 + 40 * seed, 500 + 200 * seed, seed=seed, group_size=6, input_every=5, window=6,
                               depth=4, n_tags=3 + seed, gated_share=0.3, back_share=0.05)
    net = validate_network(data)
    c = compile_network(net)
    assert c.back_link.any() and c.wta is not None and c.gated_units.size and c.disabled_units.size
    assert {u.activation_fn for u in net.units if not u.is_input} >= {"sum", "product", "max", "min", "wta"}
    engines = [Engine(c, backend="numpy")] + [_compiled_engine(net, k) for k in KERNELS]
    _ticks(engines, np.random.default_rng(seed), 60, Reference(data))


@pytest.mark.parametrize("name, arbitration", [
    pytest.param(n, a, marks=() if (n, a) in (("paper_level3.json", "fusion"), ("paper.json", "priority"))
                 else pytest.mark.slow) for n in SHIPPED for a in ("fusion", "priority")])
def test_the_backends_agree_on_the_shipped_networks_on_every_read_out(name, arbitration):
    net = load_network(networks_dir() / name)
    if arbitration == "priority" and not (net.meta or {}).get("arbitration"):
        pytest.skip(f"{name} has no fusion group to arbitrate")
    engines = [Engine(net, arbitration=arbitration, backend="numpy")] + [
        _compiled_engine(net, k, arbitration) for k in KERNELS]
    _ticks(engines, np.random.default_rng(len(name)), 80)


def test_a_restored_state_steps_on_alike_on_both_backends():
    net = random_network(200, 1200, seed=3)
    engines = [Engine(net, backend="numpy"), Engine(net, backend="compiled")]
    rng = np.random.default_rng(1)
    _ticks(engines, rng, 12)
    states = [e.state() for e in engines]
    _ticks(engines, rng, 9)
    for e, s in zip(engines, states, strict=True):
        e.restore(s)
    assert_same(engines[0], engines[1], "restored")
    # Each backend restores the other's state: the state is one value.
    swapped = [Engine(net, backend="numpy"), Engine(net, backend="compiled")]
    swapped[0].restore(states[1])
    swapped[1].restore(states[0])
    assert_same(swapped[0], engines[0], "numpy from compiled")
    assert_same(engines[1], swapped[1], "compiled from numpy")
    _ticks(engines + swapped, rng, 9)


# --- no method that lies -----------------------------------------------------------------------------------


def _call_every_member(e: Engine) -> dict[str, object]:
    """Every public member of ``Engine`` called (or read) once, in an order that leaves something to read."""
    c = e.compiled
    inputs = np.flatnonzero(c.is_input)
    first_in, compute = c.unit_ids[inputs[0]], int(np.flatnonzero(~c.is_input)[0])
    out: dict[str, object] = {}
    out["input_index"] = e.input_index(first_in)
    e.set_input(first_in, 0.5)
    e.set_inputs({c.unit_ids[i]: 0.3 for i in inputs[:3]})
    e.set_input_array(inputs, np.linspace(-1, 1, inputs.size))
    e.step()
    out["after step"] = exposed(e)
    out["settle"] = e.settle()
    out["activation"] = e.activation(c.unit_ids[compute])
    out["output"] = e.output(c.unit_ids[compute])
    out["activations"], out["outputs"], out["emitting"] = e.activations, e.outputs, e.emitting
    out["tags"], out["tags_of"] = e.tags(), e.tags_of(compute)
    out["updated_at"], out["last_contributions"] = e.updated_at, e.last_contributions()
    out["arrived_tags"] = e.arrived_tags(compute)
    e.clear_arrivals()
    out["arrived after clear"] = e.arrived_tags(compute)
    e.clamp(compute, -0.25)
    e.set_input_array(inputs, np.linspace(1, -1, inputs.size))
    e.step(2)
    out["clamps"] = e.clamps
    out["clamped"] = exposed(e)
    e.release(compute)
    state = e.state()
    e.settle()
    e.restore(state)
    out["restored"] = exposed(e)
    out["export_state"] = e.export_state()
    out["arbitration_state"] = e.arbitration_state()
    out["steps"], out["clipped_inputs"], out["settle_limit"] = e.steps, e.clipped_inputs, e.settle_limit
    out["backend"], out["compiled"] = e.backend, e.compiled is c
    return out


def _public_members() -> set[str]:
    return {name for name, _ in inspect.getmembers(Engine) if not name.startswith("_")} | {
        "steps", "clipped_inputs", "settle_limit", "backend", "compiled"}


def test_every_public_member_of_the_engine_answers_alike_on_both_backends():
    net = load_network(networks_dir() / "paper.json")
    c = compile_network(net)
    answers = [_call_every_member(Engine(c, backend=b)) for b in ("numpy", "compiled")]
    called = {name.split(" ")[0].split(".")[0] for name in answers[0]} | {"set_input", "set_inputs",
                                                                        "set_input_array", "step", "clear_arrivals",
                                                                        "clamp", "release", "state", "restore",
                                                                        "STATIC", "DERIVED"}
    assert _public_members() <= called, f"not called here: {sorted(_public_members() - called)}"
    assert answers[0].pop("backend") == "numpy" and answers[1].pop("backend") == "compiled"
    assert_alike(answers[1], answers[0], "compiled")


@pytest.mark.parametrize("backend", ["numpy", "compiled"])
def test_a_request_the_engine_cannot_answer_is_refused_by_name(backend):
    net = load_network(networks_dir() / "paper.json")
    e = Engine(net, backend=backend)
    with pytest.raises(EngineError, match="'nowhere'"):
        e.activation("nowhere")
    with pytest.raises(EngineError, match="not an input unit"):
        e.set_input("speed", 0.1)
    with pytest.raises(EngineError, match="index 100000"):
        e.clamp(100000, 0.0)
    with pytest.raises(EngineError, match="the state is of 3 units"):
        e.restore(Engine(validate_network(_three_units()), backend=backend).state())
    with pytest.raises(ValueError, match="tag_pass"):
        Engine(net, tag_pass="fast", backend=backend)
    assert isinstance(next(iter(e.export_state().values())), UnitState)


def _three_units() -> dict:
    return {"format": "finegrain.network", "version": 1,
            "units": [{"id": "a", "kind": "input"}, {"id": "b", "kind": "input"}, {"id": "s", "kind": "compute"}],
            "links": [{"source": "a", "target": "s", "weight": 1.0}, {"source": "b", "target": "s", "weight": 1.0}]}
