"""Faults that must not stop anything: a network that feeds itself, extreme inputs, sensor values out of
range; and no field of a network file is ever run as code."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from finegrain.engine import Engine
from finegrain.model import load_network, merge_fragment, validate_network
from finegrain.runtime import Runtime
from tests.waiting import until

from .strategies import examples, networks

ROOT = Path(__file__).resolve().parent.parent


@settings(max_examples=examples(200), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(networks(), st.lists(st.floats(-1e300, 1e300), min_size=1, max_size=30), st.integers(1, 30))
def test_no_network_and_no_finite_input_gives_a_value_that_is_not_finite_or_out_of_range(data, values, steps):
    """Why no unit can produce NaN: inputs and carried state are checked, every function maps a finite number
    to a finite one, and outputs are clipped to [-1, 1]."""
    e = Engine(validate_network(data))
    inputs = [u["id"] for u in data["units"] if u.get("kind") == "input"]
    for k, uid in enumerate(inputs):
        e.set_input(uid, values[k % len(values)])
    for _ in range(steps):
        e.step()
        assert np.isfinite(e.activations).all() and np.isfinite(e.outputs).all()
        assert (np.abs(e.outputs) <= 1.0).all()


# Two units exciting each other with weight 1 and a gain of 8, kicked by the vehicle's MOVEMENT input.
FEEDING_ITSELF = {
    "units": [{"id": "loop.a", "output": {"fn": "linear", "gain": 8}},
              {"id": "loop.b", "output": {"fn": "linear", "gain": 8}}],
    "links": [{"source": "movement", "target": "loop.a", "weight": 1}, {"source": "loop.a", "target": "loop.b",
              "weight": 1}, {"source": "loop.b", "target": "loop.a", "weight": 1}],
}


def test_a_network_that_feeds_itself_saturates_and_the_runtime_keeps_running():
    fragment = {"format": "finegrain.fragment", "version": 1, **FEEDING_ITSELF}
    grown = merge_fragment(load_network(ROOT / "networks" / "paper.json"), fragment)
    rt = Runtime(grown, playing=True, speed_factor=10.0).start()
    try:
        ticks = rt.ticks_run
        assert until(lambda: rt.ticks_run > ticks + 50)
        snap = rt.snapshot()
        assert rt.alive and snap.faults == 0
        out = dict(zip(snap.unit_ids, snap.outputs, strict=True))
        assert np.isfinite(snap.outputs).all() and out["loop.a"] == 1.0 and out["loop.b"] == 1.0  # saturated
    finally:
        rt.stop()


def test_no_field_of_a_network_file_is_run_as_code(tmp_path):
    """Strings that would be code if evaluated stay strings, and the app has no eval, exec or pickle at all."""
    data = load_network(ROOT / "networks" / "paper_level1.json").model_dump(mode="json", exclude_unset=True)
    marker = tmp_path / "ran"
    payload = f"__import__('pathlib').Path({str(marker)!r}).write_text('x')"
    data["name"] = payload
    data["meta"] = {**data.get("meta", {}), "note": payload, "cmd": "{{7*7}}"}
    data["groups"][0]["label"] = payload[:200]
    net = validate_network(data)
    Engine(net).step(3)
    assert net.name == payload and not marker.exists()
    for path in (ROOT / "app" / "finegrain").rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                assert node.func.id not in ("eval", "exec", "compile", "__import__"), f"{path}:{node.lineno}"
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                assert not {"pickle", "marshal", "shelve"} & {n.split(".")[0] for n in names}, f"{path}:{node.lineno}"
