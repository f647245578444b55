"""The undo log keeps changes, not networks: exact undo and redo, a small footprint."""

from __future__ import annotations

import json
import random
import tracemalloc
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from finegrain.model import load_network, network_to_data
from finegrain.runtime import Runtime
from finegrain.runtime import edits as E
from finegrain.runtime.undo import Entry, UndoLog, difference

from ..strategies import examples

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"

items = st.dictionaries(st.sampled_from("abc"), st.integers(0, 3), max_size=2)
data = st.fixed_dictionaries({"units": st.lists(items, max_size=8), "links": st.lists(items, max_size=8)},
                             optional={"name": st.text(max_size=3), "meta": st.dictionaries(st.text(max_size=2),
                                                                                          st.integers(), max_size=2)})


@settings(max_examples=examples(300), deadline=None)
@given(old=data, new=data)
def test_a_difference_goes_both_ways_exactly(old, new):
    change = difference(old, new)
    assert change.forward(old) == new
    assert change.backward(new) == old


def _random_edit(rng: random.Random, net, k: int):
    links = [(link.source, link.target) for link in net.links]
    r = rng.random()
    if r < 0.4:
        s, t = rng.choice(links)
        return E.PatchLink(source=s, target=t, weight=round(rng.uniform(-1, 1), 3))
    if r < 0.6:
        return E.PatchUnit(unit=rng.choice(net.units).id, position=[round(rng.uniform(0, 50), 2), 1.5])
    if r < 0.75:
        return E.AddUnit(unit={"id": f"extra{k}"})
    if r < 0.9:
        return [E.AddUnit(unit={"id": f"pair{k}"}), E.AddLink(link={"source": f"pair{k}", "target": "speed",
                                                                    "weight": 0.1})]
    victims = [u.id for u in net.units if u.id.startswith(("extra", "pair"))]
    return E.DeleteUnit(id=rng.choice(victims)) if victims else E.AddUnit(unit={"id": f"extra{k}"})


@pytest.mark.parametrize("n", [pytest.param(n, marks=pytest.mark.slow) for n in (100, 1000)])
def test_undo_after_many_edits_restores_the_paper_network_exactly_in_a_small_log(n):
    paper = load_network(PAPER)
    rt = Runtime(paper, playing=False)
    rng = random.Random(7)
    # The states to come back to, as compact text: the test's own, not what the runtime holds (as dicts they
    # are 2-3 MB of the count, more for a fast-loaded network, whose dump makes new numbers and strings).
    def state(net) -> str:
        return json.dumps(network_to_data(net), sort_keys=True)

    states = [state(paper)]
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        for k in range(n):
            rt.apply(_random_edit(rng, rt.network()[0], k))
            if k % 100 == 99:
                states.append(state(rt.network()[0]))
        grown = tracemalloc.get_traced_memory()[0] - base
    finally:
        tracemalloc.stop()
    log = rt.history()
    assert len(log["undo"]) == n and log["bytes"] < 1_000_000
    print(f"{n} edits: undo log {log['bytes']:,} bytes of change data, {grown:,} bytes allocated in all")
    # Everything the runtime holds beyond the first network: the log, the current network and engine.
    assert grown < 5_000_000, grown
    for k in range(n):
        rt.undo()
        if k % 100 == 99:
            assert state(rt.network()[0]) == states[-1 - (k + 1) // 100]
    assert network_to_data(rt.network()[0]) == network_to_data(paper)
    for _ in range(n):
        rt.redo()
    assert state(rt.network()[0]) == states[-1]


def test_the_history_lists_changes_newest_first_and_a_new_edit_drops_the_redo_side():
    rt = Runtime(load_network(PAPER), playing=False)
    rt.apply(E.SetEnabled(behavior="pursue_goal", enabled=False))
    rt.apply([E.AddUnit(unit={"id": "a"}), E.AddLink(link={"source": "a", "target": "speed", "weight": -0.5})])
    h = rt.history()
    assert [e["text"] for e in h["undo"]] == ["add compute unit a; add link a -> speed (-0.5)",
                                              "disable behavior pursue_goal"]
    assert h["undo"][0]["ops"] == ["add_unit", "add_link"]
    rt.undo()
    assert [e["text"] for e in rt.history()["redo"]] == ["add compute unit a; add link a -> speed (-0.5)"]
    rt.apply(E.AddUnit(unit={"id": "b"}))
    assert rt.history()["redo"] == [] and rt.history(last=1)["undo"][0]["text"] == "add compute unit b"


def test_the_log_drops_its_oldest_entries_beyond_its_bounds():
    log = UndoLog(depth=3, max_bytes=10_000)
    for k in range(5):
        log.record(Entry(f"edit {k}", ("add_unit",), difference({"units": []}, {"units": [{"id": f"u{k}"}]})))
    assert [e.text for e in log.undo] == ["edit 2", "edit 3", "edit 4"]
    big = difference({"units": []}, {"units": [{"id": "x" * 6000}]})
    log.record(Entry("big 1", (), big))
    log.record(Entry("big 2", (), big))
    assert [e.text for e in log.undo] == ["big 2"] and log.bytes < 10_000


def test_the_newest_entry_stays_even_when_it_alone_is_over_the_bytes_bound():
    log = UndoLog(depth=3, max_bytes=1_000)
    log.record(Entry("small", (), difference({"units": []}, {"units": [{"id": "a"}]})))
    log.record(Entry("huge", (), difference({"units": []}, {"units": [{"id": "x" * 5000}]})))
    assert [e.text for e in log.undo] == ["huge"]
