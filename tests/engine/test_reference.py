"""The vectorized engine against the plain-Python reference of the spec, on random networks."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from finegrain.engine import Engine, compile_network
from finegrain.engine.kernel import KernelNetwork
from finegrain.model import validate_network

from ..reference import Reference, back_links
from ..strategies import examples, frames, networks, wta_loop_networks

LAYOUTS = st.sampled_from([None, "reduceat", "columns"])
TAG_PASSES = st.sampled_from(["auto", "sparse", "dense"])
SETTINGS = settings(max_examples=examples(300), deadline=None, suppress_health_check=[HealthCheck.too_slow])


def assert_same(engine: Engine, ref: Reference, where: str) -> None:
    ids = engine.compiled.unit_ids
    for i, uid in enumerate(ids):
        assert engine.outputs[i] == pytest.approx(ref.O[uid], abs=1e-9), f"{where}: output of {uid}"
        assert engine.activations[i] == pytest.approx(ref.A[uid], abs=1e-9), f"{where}: activation of {uid}"
    assert engine.tags() == ref.emitting(), f"{where}: tags"


# The numpy engine, the compiled kernel in one pass, and the kernel split into chunks for threads.
BACKENDS = ["numpy", "compiled", "compiled-threads"]


def make_engine(net, backend: str, layout: str | None = None, tag_pass: str = "auto") -> Engine:
    compiled = compile_network(net, layout=layout)
    if backend == "compiled-threads":  # force the threaded pass on a small network
        compiled.kernel_cache["kernel"] = KernelNetwork(compiled, threads=2, parallel_links=0)
        backend = "compiled"
    return Engine(compiled, tag_pass=tag_pass, backend=backend)


def run_both(data: dict, frame_list: list[dict], layout: str | None, tag_pass: str, backend: str) -> None:
    net = validate_network(data)
    engine = make_engine(net, backend, layout, tag_pass)
    ref = Reference(data)
    for k, frame in enumerate(frame_list):
        engine.set_inputs(frame["inputs"])
        for uid, v in frame["inputs"].items():
            ref.set_input(uid, v)
        assert_same(engine, ref, f"frame {k} after inputs")
        for s in range(frame["steps"]):
            engine.step()
            ref.step()
            assert_same(engine, ref, f"frame {k} step {s + 1}")


@st.composite
def cases(draw, acyclic=None):
    data = draw(networks(acyclic=acyclic))
    return data, draw(frames(data))


@pytest.mark.parametrize("backend", BACKENDS)
@SETTINGS
@given(cases(acyclic=True), LAYOUTS, TAG_PASSES)
def test_acyclic_networks_match_reference(backend, case, layout, tag_pass):
    run_both(*case, layout, tag_pass, backend)


@pytest.mark.parametrize("backend", BACKENDS)
@SETTINGS
@given(cases(acyclic=False), LAYOUTS, TAG_PASSES)
def test_cyclic_networks_match_reference(backend, case, layout, tag_pass):
    run_both(*case, layout, tag_pass, backend)


@settings(max_examples=examples(300), deadline=None)
@given(networks())
def test_back_links_match_reference_search(data):
    compiled = compile_network(validate_network(data))
    assert set(compiled.back_link.nonzero()[0].tolist()) == back_links(data)


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=examples(100), deadline=None)
@given(cases(acyclic=False))
def test_tags_die_out_within_compute_units_plus_one(backend, case):
    data, frame_list = case
    engine = make_engine(validate_network(data), backend)
    for frame in frame_list:
        engine.set_inputs(frame["inputs"])
    engine.step(engine.compiled.n_compute + 1)
    assert engine.tags() == {}


@st.composite
def wta_loop_cases(draw):
    data = draw(wta_loop_networks())
    return data, draw(frames(data))


def _kernel_state(engine: Engine) -> bytes:
    return engine._A.tobytes() + engine._O.tobytes() + engine._T.tobytes()


@settings(max_examples=examples(200), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(cases(acyclic=False), cases(acyclic=True), wta_loop_cases()), st.data())
def test_sparse_steps_match_full_steps_bit_for_bit(case, data):
    """The kernel's sparse steps (after a call's first, only the units whose sources changed) against every
    unit computed in every step: the same activations, outputs and tags to the last bit, and the reference's;
    the steps of each frame in one call (the lists of what changed kept from call to call), then settled;
    a frame may first hold a unit at a value (written outside the kernel: the next step computes all)."""
    net_data, frame_list = case
    net = validate_network(net_data)
    engines = []
    for sparse in (True, False):
        compiled = compile_network(net)
        compiled.kernel_cache["kernel"] = KernelNetwork(compiled, sparse=sparse, sparse_links=10**9)
        engines.append(Engine(compiled, backend="compiled"))
    assert engines[0]._kernel.sparse and not engines[1]._kernel.sparse
    ref: Reference | None = Reference(net_data)
    for k, frame in enumerate(frame_list):
        steps = frame["steps"] + data.draw(st.integers(0, 3))
        held = data.draw(st.none() | st.tuples(st.integers(0, len(net.units) - 1), st.floats(-1, 1)))
        for e in engines:
            if held is not None:
                e.clamp(*held)
            e.set_inputs(frame["inputs"])
            e.step(steps)
            if held is not None:
                e.release(held[0])
        assert _kernel_state(engines[0]) == _kernel_state(engines[1]), f"frame {k}"
        if held is not None:  # the reference has no holds: it follows the engines' state from here
            ref = None
        if ref is not None:
            for uid, v in frame["inputs"].items():
                ref.set_input(uid, v)
            for _ in range(steps):
                ref.step()
            assert_same(engines[0], ref, f"frame {k} after {steps} steps")
    assert engines[0].settle() == engines[1].settle()
    assert _kernel_state(engines[0]) == _kernel_state(engines[1]), "settled"


@pytest.mark.parametrize("backend", BACKENDS)
@SETTINGS
@given(wta_loop_cases(), LAYOUTS, TAG_PASSES)
def test_wta_groups_with_inner_links_and_loops_match_reference(backend, case, layout, tag_pass):
    run_both(*case, layout, tag_pass, backend)


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=examples(300), deadline=None)
@given(wta_loop_cases())
def test_wta_groups_with_inner_links_and_loops_go_quiet_within_the_bound(backend, case):
    """The spec's rule (a group's wta units are one node of the search) stops tags that would go round
    through a group: after the last input is set, no tag is left within compute units + 1 steps."""
    data, frame_list = case
    assert back_links(data) == set(compile_network(validate_network(data)).back_link.nonzero()[0].tolist())
    engine, ref = make_engine(validate_network(data), backend), Reference(data)
    for frame in frame_list:
        engine.set_inputs(frame["inputs"])
        for uid, v in frame["inputs"].items():
            ref.set_input(uid, v)
        engine.step(frame["steps"])
        for _ in range(frame["steps"]):
            ref.step()
    bound = engine.compiled.n_compute + 1
    assert engine.settle() <= bound
    assert engine.tags() == {}
    for _ in range(bound):
        ref.step()
    assert ref.emitting() == {}


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_link_inside_a_wta_group_is_a_back_link(backend):
    """A member feeding another member of its group: the group is one node on the path, so the link is a
    back link and the tag stops after the group has passed it on once."""
    data = {"format": "finegrain.network", "version": 1, "groups": [{"id": "g"}],
            "units": [{"id": "x", "kind": "input"}, {"id": "a", "group": "g", "activation": "wta"},
                      {"id": "b", "group": "g", "activation": "wta"}],
            "links": [{"source": "x", "target": "a", "weight": 1}, {"source": "b", "target": "a", "weight": 0.5}]}
    assert compile_network(validate_network(data)).back_link.tolist() == [False, True]
    assert back_links(data) == {1}
    engine = make_engine(validate_network(data), backend)
    ref = Reference(data)
    engine.set_input("x", 1.0)
    ref.set_input("x", 1.0)
    engine.step()
    ref.step()
    assert engine.tags() == ref.emitting() == {"a": ["x"], "b": ["x"]}
    assert engine.settle() == 1
    ref.step()
    assert engine.tags() == ref.emitting() == {}
