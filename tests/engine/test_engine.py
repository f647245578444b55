"""The spec's step semantics on small hand-made networks, through the public engine API."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from finegrain.build import NetworkBuilder, random_network
from finegrain.engine import Engine, EngineError, compile_network
from finegrain.engine.kernel import KernelNetwork
from finegrain.model import validate_network

from ..reference import Reference


def selective_update_network():
    """The paper's latch in miniature: MOVEMENT lowers SAFE TRAJECTORY; TURN CHOICES ignores it."""
    b = NetworkBuilder(name="latch")
    length = b.input("length", tag="length")
    movement = b.input("movement", tag="movement")
    b.unit("safe_trajectory")
    b.unit("turn_choices", update_on=["length"])
    b.unit("speed")
    b.link(length, "safe_trajectory", 1.0)
    b.link(movement, "safe_trajectory", -0.5)
    b.link("safe_trajectory", "turn_choices", 1.0)
    b.link("safe_trajectory", "speed", 1.0)
    return b.build()


def test_gated_unit_keeps_value_when_only_movement_tag_arrives():
    e = Engine(selective_update_network())
    e.set_input("length", 0.8)
    assert e.settle() == 3
    assert e.output("turn_choices") == pytest.approx(0.8)
    assert e.output("speed") == pytest.approx(0.8)

    e.set_input("movement", 0.4)
    e.step()
    assert e.tags() == {"safe_trajectory": ["movement"]}
    e.step()
    # The ungated unit downstream of the same inputs changes; the gated one keeps its value
    # and stops the tag.
    assert e.output("speed") == pytest.approx(0.6)
    assert e.output("turn_choices") == pytest.approx(0.8)
    assert e.tags() == {"speed": ["movement"]}
    e.step()
    assert e.tags() == {}

    e.set_input("length", 0.9)
    e.settle()
    assert e.output("turn_choices") == pytest.approx(0.7)


def cycle_network():
    b = NetworkBuilder(name="cycle")
    b.input("x")
    for name in ("a", "b", "c"):
        b.unit(name, output={"fn": "linear", "gain": 0.5, "bias": 0.1})
    b.link("x", "a", 1.0)
    b.link("a", "b", 1.0)
    b.link("b", "c", 1.0)
    b.link("c", "a", 0.5)  # back link: closes the cycle
    return b.build()


def test_cycle_tags_die_out_and_values_keep_flowing():
    net = cycle_network()
    c = compile_network(net)
    assert c.back_link.tolist() == [False, False, False, True]
    e = Engine(net)
    e.set_input("x", 0.4)
    n_steps = e.settle()
    assert n_steps <= c.n_compute + 1
    assert e.tags() == {}
    before = e.outputs
    e.step(5)  # no tags, yet values keep flowing around the cycle
    assert not np.allclose(before, e.outputs)
    e.step(200)  # and the fixed point is reached without hanging
    a = e.output("a")
    assert a == pytest.approx(0.5 * (0.4 + 0.5 * e.output("c")) + 0.1)
    assert e.output("b") == pytest.approx(0.5 * a + 0.1)


def test_wta_tie_goes_to_lowest_index_and_group_passes_union():
    b = NetworkBuilder()
    b.input("p", tag="p")
    b.input("q", tag="q")
    choices = b.place_coded("chosen", 3, activation="wta")
    b.link("p", choices[1], 0.5)
    b.link("q", choices[2], 0.5)
    e = Engine(b.build())
    e.set_inputs({"p": 1.0, "q": 1.0})
    e.step()
    assert [e.activation(u) for u in choices] == [0.0, 1.0, 0.0]
    assert e.tags() == {u: ["p", "q"] for u in choices}


def test_disabled_behavior_holds_output_at_zero_but_passes_tags():
    b = NetworkBuilder()
    b.behavior("pursue_goal", 2, enabled=False)
    b.group("gradient_field", behavior="pursue_goal")
    b.input("gradient_field.0", group="gradient_field", tag="gradient")
    b.group("follow_gradient", behavior="pursue_goal")
    b.unit("follow_gradient.0", group="follow_gradient")
    b.unit("after")
    b.link("gradient_field.0", "follow_gradient.0", 1.0)
    b.link("follow_gradient.0", "after", 1.0)
    net = b.build()
    e = Engine(net)
    e.set_input("gradient_field.0", 0.7)
    assert e.activation("gradient_field.0") == pytest.approx(0.7)
    assert e.output("gradient_field.0") == 0.0
    e.step(2)
    assert e.activation("follow_gradient.0") == 0.0  # it reads a held input
    assert e.tags() == {"after": ["gradient"]}

    # Switched back on (recompile, state carried over), the unit's own output returns.
    on = net.model_copy(update={"behaviors": [net.behaviors[0].model_copy(update={"enabled": True})]})
    e2 = Engine(on, state=e.export_state())
    assert e2.output("gradient_field.0") == pytest.approx(0.7)


def test_many_tags_use_several_words():
    b = NetworkBuilder()
    inputs = [b.input(f"in{k}") for k in range(70)]
    b.unit("gated", update_on=["in69"])
    b.unit("ungated")
    b.all_to_one(inputs, "gated", 0.01)
    b.all_to_one(inputs, "ungated", 0.01)
    e = Engine(b.build())
    assert e.compiled.n_words == 2
    e.set_inputs({"in0": 1.0, "in68": 1.0})
    e.step()
    assert e.tags() == {"ungated": ["in0", "in68"]}
    assert e.output("gated") == 0.0
    e.set_input("in69", 1.0)
    e.step()
    assert e.tags() == {"gated": ["in69"], "ungated": ["in69"]}
    assert e.output("gated") == pytest.approx(0.03)


def test_setting_an_input_twice_keeps_the_last_value_and_one_tag():
    e = Engine(selective_update_network())
    e.set_input("length", 0.2)
    e.set_input("length", 0.5)
    assert e.tags() == {"length": ["length"]}
    e.step()
    assert e.output("safe_trajectory") == pytest.approx(0.5)


@pytest.mark.parametrize("uid, value, message", [
    ("nope", 0.5, "no unit has the id 'nope'"),
    ("speed", 0.5, "not an input unit"),
    ("length", float("nan"), "finite number"),
    ("length", float("inf"), "finite number"),
    ("length", True, "finite number"),
    ("length", "0.5", "finite number"),
])
def test_bad_inputs_are_refused_and_change_nothing(uid, value, message):
    e = Engine(selective_update_network())
    e.set_input("length", 0.3)
    before = (e.activations, e.outputs, e.tags())
    with pytest.raises(EngineError, match=message):
        e.set_inputs({"movement": 0.9, uid: value})
    assert np.array_equal(before[0], e.activations) and np.array_equal(before[1], e.outputs)
    assert before[2] == e.tags()


@pytest.mark.parametrize("backend", ["numpy", "compiled"])
def test_inputs_are_clipped_and_counted(backend):
    e = Engine(selective_update_network(), backend=backend)
    e.set_input("length", 7.0)
    assert e.activation("length") == 1.0
    idx = np.array([e.input_index("length"), e.input_index("movement")])
    e.set_input_array(idx, np.array([0.5, -3.0]))
    assert e.activation("movement") == -1.0 and e.clipped_inputs == 2
    assert e.tags() == {"length": ["length"], "movement": ["movement"]}
    e.set_input_array(idx, np.array([1, 0], dtype=np.int8))  # any numbers, as float64
    assert e.activation("length") == 1.0 and e.output("movement") == 0.0 and e.clipped_inputs == 2


@pytest.mark.parametrize("backend", ["numpy", "compiled"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_the_hot_path_refuses_values_that_are_not_finite_and_sets_nothing(bad, backend):
    e = Engine(selective_update_network(), backend=backend)
    e.set_input("length", 0.25)
    e.settle()
    idx = np.array([e.input_index("movement"), e.input_index("length")])
    with pytest.raises(EngineError, match="input 'length': expected a finite number"):
        e.set_input_array(idx, np.array([0.5, bad]))
    assert e.activation("length") == 0.25 and e.activation("movement") == 0.0 and e.tags() == {}
    with pytest.raises(EngineError, match=r"\(1,\) values for \(2,\) inputs"):
        e.set_input_array(idx, np.array([0.5]))


def test_a_carried_state_that_is_not_finite_is_refused():
    net = selective_update_network()
    state = Engine(net).export_state()
    uid = next(iter(state))
    state[uid] = dataclasses.replace(state[uid], output=math.nan)
    with pytest.raises(EngineError, match="state of"):
        Engine(net, state=state)


def test_same_frames_give_identical_runs():
    net = random_network(600, 4000, seed=3)

    def run():
        e = Engine(net)
        rng = np.random.default_rng(11)
        inputs = np.flatnonzero(e.compiled.is_input)
        trace = []
        for _ in range(40):
            e.set_input_array(inputs, rng.uniform(-1, 1, inputs.size))
            e.step(3)
            trace.append((e.outputs, e.activations, e.tags()))
        return trace

    a, b = run(), run()
    for (o1, a1, t1), (o2, a2, t2) in zip(a, b, strict=True):
        assert np.array_equal(o1, o2) and np.array_equal(a1, a2) and t1 == t2


def test_state_carries_over_a_recompile_by_unit_id():
    net = selective_update_network()
    e = Engine(net)
    e.set_input("length", 0.8)
    e.settle()
    b = NetworkBuilder()
    for u in net.units:
        b.units.append(u.model_dump(exclude_unset=True))
    b.links = [link.model_dump(exclude_unset=True) for link in net.links]
    b.unit("extra")
    b.link("speed", "extra", 1.0)
    e2 = Engine(b.build(), state=e.export_state())
    assert e2.output("turn_choices") == pytest.approx(0.8)
    assert e2.output("extra") == 0.0
    e2.step()
    assert e2.output("extra") == pytest.approx(0.8)


@pytest.mark.slow
def test_layouts_and_tag_passes_agree_on_a_large_random_network():
    net = random_network(6000, 60000, seed=5)
    engines = [Engine(compile_network(net, layout=lay), tag_pass=tp, backend="numpy")
               for lay in ("reduceat", "columns", None) for tp in ("sparse", "dense", "auto")]
    modes = {op.starts is None for op in engines[-1].compiled.activation_ops}
    threaded = compile_network(net)
    threaded.kernel_cache["kernel"] = KernelNetwork(threaded, threads=2, parallel_links=0)
    engines += [Engine(net, backend="compiled"), Engine(threaded, backend="compiled")]
    assert modes == {True, False}, "the automatic layout mixes reduceat and columns here"
    rng = np.random.default_rng(2)
    inputs = np.flatnonzero(engines[0].compiled.is_input)
    for _ in range(30):
        idx = inputs[rng.random(inputs.size) < 0.3]
        vals = rng.uniform(-1, 1, idx.size)
        for e in engines:
            e.set_input_array(idx, vals)
            e.step()
        for e in engines[1:]:
            np.testing.assert_allclose(e.outputs, engines[0].outputs, atol=1e-9)
            assert e.tags() == engines[0].tags()


@pytest.mark.parametrize("arbitration", ["fusion", "priority"])
def test_backends_agree_on_the_paper_network(arbitration):
    """The compiled kernel against the numpy engine on the vehicle network, with a disabled behavior
    and, under priority, the fusion group replaced by the commanding behavior's choice."""
    from finegrain.build.paper import paper

    net = paper()
    data = net.model_dump(mode="json", exclude_unset=True)
    data["behaviors"][-1]["enabled"] = False
    variants = [paper(), validate_network(data)]
    for n in variants:
        engines = [Engine(n, arbitration=arbitration, backend=b) for b in ("numpy", "compiled")]
        assert [e.backend for e in engines] == ["numpy", "compiled"]
        rng = np.random.default_rng(4)
        inputs = np.flatnonzero(engines[0].compiled.is_input)
        for k in range(60):
            idx = inputs[rng.random(inputs.size) < 0.5]
            vals = rng.uniform(-1, 1, idx.size)
            steps = []
            for e in engines:
                e.set_input_array(idx, vals)
                steps.append(e.settle() if k % 2 else (e.step(3), 3)[1])
            assert steps[0] == steps[1]
            np.testing.assert_allclose(engines[1].outputs, engines[0].outputs, atol=1e-12)
            np.testing.assert_allclose(engines[1].activations, engines[0].activations, atol=1e-12)
            assert engines[1].tags() == engines[0].tags()
            assert engines[1].arbitration_state() == engines[0].arbitration_state()


def test_an_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="backend must be one of auto, numpy, compiled"):
        Engine(selective_update_network(), backend="fast")


@pytest.mark.parametrize("scale", [1.0, 1e200])
def test_piecewise_with_many_distinct_curves_matches_reference(scale):
    """More distinct curves than np.interp is used for (or y too large for its slopes):
    the padded vectorized path, against the reference."""
    from ..reference import Reference

    b = NetworkBuilder()
    b.input("x")
    for k in range(12):
        pts = [[-1, -scale], [-0.5 + k / 40, 0.1 * k * scale], [0.25, -0.2 * scale],
               [0.75 - k / 50, scale]][: 2 + k % 3]
        pts.sort(key=lambda p: p[0])
        b.unit(f"p{k}", output={"fn": "piecewise", "points": pts})
        b.link("x", f"p{k}", 1.0)
    net = b.build()
    e = Engine(net)
    assert {op.fn for op in e.compiled.output_ops} == {"piecewise"}
    ref = Reference(b.data())
    for v in (-1.0, -0.6, -0.3, 0.0, 0.2, 0.5, 0.7, 0.9, 1.0):
        e.set_input("x", v)
        ref.set_input("x", v)
        e.step()
        ref.step()
        for i, uid in enumerate(e.compiled.unit_ids):
            assert e.outputs[i] == pytest.approx(ref.O[uid], abs=1e-9), (v, uid)


def test_piecewise_units_sharing_a_curve_use_one_interp():
    b = NetworkBuilder()
    b.input("x")
    curve = {"fn": "piecewise", "points": [[-1, 0], [0, 0.2], [1, 1]]}
    units = b.place_coded("follow", 5, output=curve)
    b.one_to_all("x", units, 1.0)
    e = Engine(b.build())
    assert [op.fn for op in e.compiled.output_ops] == ["interp"]
    e.set_input("x", 0.5)
    e.step()
    assert e.output("follow.3") == pytest.approx(0.6)


def test_a_piecewise_value_of_zero_feeding_a_threshold_matches_the_reference():
    """Found by hypothesis: np.interp gave exactly 0 at A = 0 on this curve where (1-t)*y0 + t*y1 gives
    -2.8e-17, and the threshold after it flipped. Every path now uses the second form, as the reference."""
    data = {"format": "finegrain.network", "version": 1, "units": [
        {"id": "curve", "output": {"fn": "piecewise", "points": [[-1, -2], [-0.25, -0.25], [0.5, 0.5], [0.75, -2]]}},
        {"id": "gate", "output": {"fn": "threshold"}}],
        "links": [{"source": "curve", "target": "gate", "weight": 0.125}]}
    e, ref = Engine(validate_network(data)), Reference(data)
    for _ in range(3):
        e.step()
        ref.step()
        assert e.output("gate") == ref.O["gate"] and e.output("curve") == ref.O["curve"]
