"""The engine's explaining read-outs (what each unit's last update used, tags that arrived) and its clamps."""

from __future__ import annotations

import numpy as np
import pytest

from finegrain.engine import Engine, EngineError
from finegrain.model import validate_network


def _gated() -> Engine:
    """a (tag a), b (tag b) -> s = a + b, gated on a; t = s (ungated)."""
    return Engine(validate_network({
        "format": "finegrain.network", "version": 1,
        "units": [{"id": "a", "kind": "input", "tag": "a"}, {"id": "b", "kind": "input", "tag": "b"},
                  {"id": "s", "kind": "compute", "update_on": ["a"]}, {"id": "t", "kind": "compute"}],
        "links": [{"source": "a", "target": "s", "weight": 0.5}, {"source": "b", "target": "s", "weight": 1.0},
                  {"source": "s", "target": "t", "weight": 1.0}]}), backend="numpy")  # clamps: numpy


def test_a_held_unit_reports_the_contributions_of_its_last_update():
    e = _gated()
    e.set_inputs({"a": 0.4, "b": 0.3})
    e.settle()
    s = e.compiled.index["s"]
    step = int(e.updated_at[s])
    assert step == 1 and e.activation("s") == pytest.approx(0.5)
    e.set_inputs({"b": -0.9})  # b's tag does not open s: s holds
    e.settle()
    c = e.last_contributions()
    into_s = [k for k, t in enumerate(e.compiled.link_target) if t == s]
    assert int(e.updated_at[s]) == step
    assert sum(c[k] for k in into_s) == pytest.approx(e.activation("s"), abs=1e-12)
    assert sorted(c[k] for k in into_s) == pytest.approx([0.2, 0.3])
    assert e.arrived_tags(s) >= {"a", "b"}
    e.clear_arrivals()
    assert e.arrived_tags(s) == frozenset()


def test_a_clamp_holds_a_compute_unit_and_an_input_and_release_restores_the_stream():
    e = _gated()
    ia, it = e.compiled.index["a"], e.compiled.index["t"]
    e.clamp(it, -0.7)
    e.set_inputs({"a": 0.8, "b": 0.0})
    e.settle()
    assert e.activation("t") == e.output("t") == -0.7 and e.clamps == {it: -0.7}
    e.clamp(ia, 1.0)  # emits a's tag: s takes the clamped value
    e.settle()
    assert e.activation("s") == pytest.approx(0.5)
    e.set_inputs({"a": 0.2})  # the stream goes on beside the clamp
    e.settle()
    assert e.output("a") == 1.0 and e.activation("s") == pytest.approx(0.5)
    e.release(ia)
    e.release(it)
    e.settle()
    assert e.output("a") == pytest.approx(0.2) and e.activation("s") == pytest.approx(0.1)
    assert e.activation("t") == pytest.approx(0.1) and e.clamps == {}


def test_a_clamp_out_of_range_or_on_no_unit_is_refused_and_changes_nothing():
    e = _gated()
    with pytest.raises(EngineError, match="from -1 to 1"):
        e.clamp(0, 1.5)
    with pytest.raises(EngineError, match="index 9"):
        e.clamp(9, 0.0)
    assert e.clamps == {} and np.all(e.activations == 0)
