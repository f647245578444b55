"""Every network file shipped in networks/ loads, compiles and runs (with its frames, if it has them)."""

from __future__ import annotations

import json

import pytest

from finegrain.engine import Engine
from finegrain.engine.evaluate import evaluate
from finegrain.model import Frames, dump_fragment, dump_network, load_fragment, load_network, merge_fragment
from finegrain.resources import networks_dir

NETWORKS = networks_dir()
FILES = sorted(p for p in NETWORKS.rglob("*.json")
               if not p.name.endswith(".frames.json") and p.parent.name not in ("behaviors", "autosave", "suites"))
FRAGMENTS = sorted((NETWORKS / "behaviors").glob("*.json"))


def test_there_are_networks():
    assert FILES


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(NETWORKS)) for p in FILES])
def test_network_file_loads_compiles_and_runs(path):
    net = load_network(path)
    assert dump_network(net) == path.read_text(), "shipped files are in canonical form"
    engine = Engine(net)
    inputs = [u.id for u in net.units if u.is_input]
    engine.set_inputs({u: 0.5 for u in inputs})
    engine.settle()
    assert engine.tags() == {}
    frames_file = path.with_suffix(".frames.json")
    if frames_file.exists():
        frames = Frames.model_validate(json.loads(frames_file.read_text()))
        steps = evaluate(net, frames)["steps"]
        assert len(steps) == sum(f.steps for f in frames.frames)


@pytest.mark.parametrize("path", FRAGMENTS, ids=[p.name for p in FRAGMENTS])
def test_behavior_fragment_merges_into_the_levels_below_and_runs(path):
    frag = load_fragment(path)
    assert dump_fragment(frag) == path.read_text()
    # ESCAPE (level 3) builds on PURSUE GOAL: it joins the paper network; PURSUE GOAL joins level 1.
    base = "paper.json" if path.name == "escape.json" else "paper_level1.json"
    net = merge_fragment(load_network(NETWORKS / base), frag)
    engine = Engine(net)
    engine.set_inputs({u.id: 0.5 for u in net.units if u.is_input})
    engine.settle()
    assert engine.tags() == {}
