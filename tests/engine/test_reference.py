"""The vectorized engine against the plain-Python reference of the spec, on random networks."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from app.engine import Engine, compile_network
from app.model import validate_network

from ..reference import Reference, back_links
from ..strategies import examples, frames, networks

SETTINGS = settings(max_examples=examples(300), deadline=None, suppress_health_check=[HealthCheck.too_slow])


def assert_same(engine: Engine, ref: Reference, where: str) -> None:
    ids = engine.compiled.unit_ids
    for i, uid in enumerate(ids):
        assert engine.outputs[i] == pytest.approx(ref.O[uid], abs=1e-9), f"{where}: output of {uid}"
        assert engine.activations[i] == pytest.approx(ref.A[uid], abs=1e-9), f"{where}: activation of {uid}"
    assert engine.tags() == ref.emitting(), f"{where}: tags"


def run_both(data: dict, frame_list: list[dict], layout: str | None, tag_pass: str) -> None:
    net = validate_network(data)
    engine = Engine(compile_network(net, layout=layout), tag_pass=tag_pass)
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


@SETTINGS
@given(cases(acyclic=True), st.sampled_from([None, "reduceat", "columns"]), st.sampled_from(["auto", "sparse", "dense"]))
def test_acyclic_networks_match_reference(case, layout, tag_pass):
    run_both(*case, layout, tag_pass)


@SETTINGS
@given(cases(acyclic=False), st.sampled_from([None, "reduceat", "columns"]), st.sampled_from(["auto", "sparse", "dense"]))
def test_cyclic_networks_match_reference(case, layout, tag_pass):
    run_both(*case, layout, tag_pass)


@settings(max_examples=examples(300), deadline=None)
@given(networks())
def test_back_links_match_reference_search(data):
    compiled = compile_network(validate_network(data))
    assert set(compiled.back_link.nonzero()[0].tolist()) == back_links(data)


def wta_group_feeds_itself(data: dict) -> bool:
    """Whether a wta unit reaches a unit of its own group along forward links.

    The spec lets such a group re-emit, through its union of tags, a tag that
    came back to it, so there tags can circulate; everywhere else they die out.
    """
    back = back_links(data)
    out: dict[str, list[str]] = {}
    for k, link in enumerate(data["links"]):
        if k not in back:
            out.setdefault(link["source"], []).append(link["target"])
    groups: dict[str, set[str]] = {}
    for u in data["units"]:
        if u.get("activation") == "wta":
            groups.setdefault(u["group"], set()).add(u["id"])
    for members in groups.values():
        seen, todo = set(), [t for m in members for t in out.get(m, [])]
        while todo:
            v = todo.pop()
            if v in members:
                return True
            if v not in seen:
                seen.add(v)
                todo += out.get(v, [])
    return False


@settings(max_examples=examples(100), deadline=None)
@given(cases(acyclic=False))
def test_tags_die_out_within_compute_units_plus_one(case):
    data, frame_list = case
    assume(not wta_group_feeds_itself(data))
    engine = Engine(validate_network(data))
    for frame in frame_list:
        engine.set_inputs(frame["inputs"])
    n_compute = engine.compiled.n_compute
    engine.step(n_compute + 1)
    assert engine.tags() == {}


def test_settle_is_bounded_when_a_wta_group_feeds_itself():
    """A wta group whose member feeds another member keeps a tag alive (spec: the group
    passes on the union); settle still stops after compute units + 1 steps."""
    data = {"format": "finegrain.network", "version": 1, "groups": [{"id": "g"}],
            "units": [{"id": "x", "kind": "input"}, {"id": "a", "group": "g", "activation": "wta"},
                      {"id": "b", "group": "g", "activation": "wta"}],
            "links": [{"source": "x", "target": "a", "weight": 1}, {"source": "b", "target": "a", "weight": 0.5}]}
    assert wta_group_feeds_itself(data)
    engine = Engine(validate_network(data))
    ref = Reference(data)
    engine.set_input("x", 1.0)
    ref.set_input("x", 1.0)
    assert engine.settle() == 3
    for _ in range(3):
        ref.step()
    assert engine.tags() == ref.emitting() == {"a": ["x"], "b": ["x"]}
