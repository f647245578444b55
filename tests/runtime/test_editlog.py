"""The edit log: any kept revision rebuilt exactly from the changes, and a recording across hundreds of revisions
that keeps no network per revision yet goes back across them bit for bit."""

from __future__ import annotations

import gc
import io
from pathlib import Path

import numpy as np
import pytest

from finegrain.engine import compile_network
from finegrain.model import Network, load_network, network_to_data
from finegrain.runtime import Runtime, edits
from finegrain.runtime.editlog import EditLog

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"


@pytest.fixture(scope="module")
def paper():
    return load_network(PAPER)


def _install_nothing(network: Network, revision: int) -> None:
    pass


def _weight(net: Network, k: int, w: float) -> edits.PatchLink:
    link = net.links[k]
    return edits.PatchLink(source=link.source, target=link.target, weight=w)


def test_every_kept_revision_is_rebuilt_exactly_and_compiles_alike(paper):
    log = EditLog(paper)
    seen = {0: network_to_data(paper)}
    for k in range(12):
        log.apply([_weight(log.network, k, -0.25 * (k % 4))], _install_nothing)
        seen[log.revision] = network_to_data(log.network)
    log.apply([edits.DeleteUnit(id="speed")], _install_nothing)
    seen[log.revision] = network_to_data(log.network)
    for _ in range(3):
        log.undo(_install_nothing)
        seen[log.revision] = network_to_data(log.network)
    log.redo(_install_nothing)
    seen[log.revision] = network_to_data(log.network)
    assert log.revision == 17
    for rev in (3, 16, 0, 13, 1, 15):  # from the nearest one at hand, either way
        assert network_to_data(log.network_at(rev)) == seen[rev], rev
    again, compiled = log.compiled_at(13, "fusion"), compile_network(log.network_at(13))
    assert again is log.compiled_at(13, "fusion")  # kept once compiled
    assert again.unit_ids == compiled.unit_ids and np.array_equal(again.link_weight, compiled.link_weight)
    log.keep_from(10)
    assert network_to_data(log.network_at(10)) == seen[10]
    with pytest.raises(LookupError, match=r"revision 9 is no longer kept \(the log goes back to revision 10\)"):
        log.network_at(9)


def test_a_failed_install_changes_nothing(paper):
    log = EditLog(paper)

    def refuse(network: Network, revision: int) -> None:
        raise ValueError("does not compile")

    with pytest.raises(ValueError, match="does not compile"):
        log.apply([_weight(paper, 0, 0.5)], refuse)
    assert (log.revision, log.network, log.history()["undo"]) == (0, paper, [])


def _records(rt: Runtime, first: int, last: int) -> dict:
    with np.load(io.BytesIO(rt.export_recording("npz", first, last))) as z:
        return {k: z[k] for k in z.files}


def test_hundreds_of_revisions_while_playing_cost_no_network_each_and_rewind_bit_for_bit(paper):
    gc.collect()
    before = sum(isinstance(o, Network) for o in gc.get_objects())  # other tests' (this worker's caches, modules)
    rt = Runtime(paper, seed=0, playing=False)
    rt.single_step(20)
    live = {}
    for tick in range(21, 61):  # three revisions between every two ticks, a unit gone and back among them
        for k in range(3):
            rt.apply(_weight(rt.network()[0], (tick * 3 + k) % 40, round(-0.9 + 0.05 * ((tick + k) % 36), 3)))
        if tick == 30:
            rt.apply(edits.DeleteUnit(id="obstacle.7"))
            rt.clamp("length.3", 0.2)
        if tick == 33:
            rt.undo()
            rt.release("length.3")
        live[tick] = rt.explain()
        rt.single_step(1)
    rt.single_step(40)
    assert rt.snapshot().revision == 122 and rt.recorded_tick(61)["revision"] == 122
    for tick in (21, 30, 31, 33, 39, 44, 59):  # re-derived across the switches of network: as it was live
        assert rt.explain(tick - 1) == live[tick], tick
    first = _records(rt, 0, 100)
    rt.rewind(59)  # the last edits came after tick 59: replayed across the switches since the keyframe at 50
    rt.single_step(41)
    again = _records(rt, 0, 100)
    assert set(again) == set(first) and all(np.array_equal(first[k], again[k], equal_nan=first[k].dtype.kind == "f")
                                            for k in first)
    gc.collect()
    networks = sum(isinstance(o, Network) for o in gc.get_objects()) - before
    rec = rt.recorder.recording
    assert len(rec.switches) == 122 and len({id(r.config) for r in rt.recorder.records(0, 100)}) > 40
    # The run's, its undo log's, the few rebuilt, one per keyframe at most: none per revision.
    assert networks <= len(rec.keyframes) + 8, networks
