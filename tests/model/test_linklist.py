"""A network read by the fast path keeps its links as arrays (``LinkList``) and the compiled scan reads them:
it behaves as the list of ``Link`` objects the plain path makes, in every use (items, dumps, copies, edits,
undo, compile), and the scan's numbers are the numbers every JSON reader gives."""

from __future__ import annotations

import copy
import json
import pickle
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from finegrain.build.random_network import random_network_data
from finegrain.engine import Engine
from finegrain.model import Link, Network, dump_network, network_to_data, plain_parse_network
from finegrain.model.fastload import fast_parse_network
from finegrain.model.links import LinkList
from finegrain.model.linkscan import _number, scan_links
from finegrain.runtime import Runtime
from finegrain.runtime.edits import AddLink, DeleteUnit, PatchLink, apply_edits
from tests.strategies import examples

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"


def _both(text: str | bytes) -> tuple[Network, Network]:
    """The network read by the fast path (links scanned) and by the plain one."""
    fast = fast_parse_network(text, scan_from=0)
    assert fast is not None and isinstance(fast.links, LinkList)
    return fast, plain_parse_network(text)


def _with_meta_and_ints() -> str:
    data = json.loads(PAPER.read_text())
    data["links"][0] = {**data["links"][0], "weight": 1}
    data["links"][1] = {**data["links"][1], "meta": {"note": [1, 2.5, None]}}
    data["links"][2] = {**data["links"][2], "meta": None}
    return json.dumps(data)


@pytest.mark.parametrize("text", [PAPER.read_text(), _with_meta_and_ints()], ids=["paper", "meta and ints"])
def test_items_slices_and_iteration_are_the_plain_links(text):
    fast, plain = _both(text)
    links, n = fast.links, len(plain.links)
    assert len(links) == n and bool(links) == bool(plain.links)
    for k in (0, 1, 2, n - 1, -1, -n):
        a, b = links[k], plain.links[k]
        assert a == b and a.model_fields_set == b.model_fields_set and type(a.weight) is type(b.weight)
    assert links[3:10] == plain.links[3:10] and links[::-7] == plain.links[::-7] and links[5:2] == []
    assert links[0] is links[0]  # made once, then kept
    assert list(links) == plain.links and list(reversed(links)) == plain.links[::-1]
    assert plain.links[4] in links and links.index(plain.links[4]) == 4 and links.count(plain.links[4]) == 1
    assert repr(links) == repr(plain.links)
    with pytest.raises(IndexError):
        links[n]
    with pytest.raises(TypeError):
        links["0"]  # type: ignore[call-overload]
    with pytest.raises(TypeError):
        hash(links)


def test_equality_with_lists_and_other_link_lists():
    fast, plain = _both(PAPER.read_text())
    again = fast_parse_network(PAPER.read_bytes(), scan_from=0)
    assert again is not None and fast.links == again.links and fast == again
    assert fast.links == plain.links and plain.links == fast.links
    assert fast.links != plain.links[:-1] and fast.links != plain.links[::-1] and fast.links != "links"
    data = json.loads(PAPER.read_text())
    data["links"][7]["weight"] = 0.125 if data["links"][7]["weight"] != 0.125 else 0.25
    other = fast_parse_network(json.dumps(data), scan_from=0)
    assert other is not None and other.links != fast.links and other != fast
    # An int weight equals the same float, and meta None equals no meta, as for Link objects.
    data = json.loads(PAPER.read_text())
    data["links"][0]["weight"] = float(data["links"][0]["weight"])
    data["links"][1]["meta"] = None
    as_given = fast_parse_network(json.dumps(data), scan_from=0)
    assert as_given is not None and as_given == fast and as_given == plain


@pytest.mark.parametrize("text", [PAPER.read_text(), _with_meta_and_ints()], ids=["paper", "meta and ints"])
def test_dumps_with_every_option_are_the_plain_ones(text):
    fast, plain = _both(text)
    for mode in ("python", "json"):
        for options in ({}, {"exclude_unset": True}, {"exclude_none": True}, {"exclude_defaults": True},
                        {"include": {"links": {0, 3}}}, {"exclude": {"links": {1: {"meta"}}}}):
            assert fast.model_dump(mode=mode, **options) == plain.model_dump(mode=mode, **options), (mode, options)
    assert fast.model_dump_json() == plain.model_dump_json()
    assert dump_network(fast) == dump_network(plain)
    assert network_to_data(fast) == json.loads(text)


def test_copies_pickles_and_validation_keep_the_network():
    fast, plain = _both(_with_meta_and_ints())
    for other in (copy.copy(fast), copy.deepcopy(fast), fast.model_copy(), fast.model_copy(deep=True),
                  pickle.loads(pickle.dumps(fast))):
        assert other == plain and dump_network(other) == dump_network(plain)
    # Validated again from its fields (a LinkList given where links are validated): the same network.
    again = Network.model_validate({name: getattr(fast, name) for name in fast.model_fields_set})
    assert again == plain and dump_network(again) == dump_network(plain)
    assert Network.model_validate(fast) is fast


def test_the_arrays_cannot_be_changed():
    fast, _ = _both(PAPER.read_text())
    with pytest.raises(ValueError):
        fast.links.ends.weight[0] = 0.5


def test_edits_on_a_scanned_network_are_edits_on_the_plain_one():
    fast, plain = _both(PAPER.read_text())
    first = plain.links[0]
    unit = plain.units[-1].id
    batch = [PatchLink(source=first.source, target=first.target, weight=-0.25),
             AddLink(link=Link(source=plain.units[-2].id, target=unit, weight=0.5)), DeleteUnit(id=plain.units[5].id)]
    a, a_data = apply_edits(fast, batch)
    b, b_data = apply_edits(plain, batch)
    assert a == b and a_data == b_data and dump_network(a) == dump_network(b)


def test_import_undo_redo_of_a_big_scanned_network():
    """Imported into a runtime (the fast path reads it: the links are scanned), undone and redone."""
    raw = json.dumps(random_network_data(3_000, 40_000, seed=5), indent=1).encode()
    assert len(raw) > 1_000_000  # big enough for parse_network to scan its links
    rt = Runtime(plain_parse_network(PAPER.read_bytes()), playing=False)
    rt.import_network(raw)
    net, _ = rt.network()
    assert isinstance(net.links, LinkList) and net == plain_parse_network(raw)
    first = net.links[0]
    rt.apply(PatchLink(source=first.source, target=first.target, weight=0.0))
    edited, _ = rt.network()
    assert edited.links[0].weight == 0.0 and edited.links[1:] == net.links[1:]
    rt.undo()
    assert rt.network()[0] == net
    rt.undo()
    assert rt.network()[0] == plain_parse_network(PAPER.read_bytes())
    rt.redo()
    assert rt.network()[0] == net


def test_scan_links_reads_the_links_or_declines():
    data = random_network_data(300, 2_000, seed=2)
    ids = [u["id"] for u in data["units"]]
    index = {u: i for i, u in enumerate(ids)}
    for text in (json.dumps(data["links"]), json.dumps(data["links"], indent=3)):
        src, tgt, w, integral = scan_links(text.encode(), ids)
        assert src.tolist() == [index[link["source"]] for link in data["links"]]
        assert tgt.tolist() == [index[link["target"]] for link in data["links"]]
        assert w.tolist() == [link["weight"] for link in data["links"]]
        assert integral.tolist() == [type(link["weight"]) is int for link in data["links"]]
    assert scan_links(b"[ ]", ids)[0].size == 0
    one = data["links"][0]
    for links in ([{**one, "meta": {}}], [{**one, "colour": 1}], [{"source": one["source"], "target": one["target"]}],
                  [{**one, "source": ids[0] + "x"}], [{**one, "target": ids[0][:-1]}], [{**one, "weight": 2}],
                  [{**one, "weight": "0.5"}], [{**one, "weight": None}], [{**one, "weight": True}], [1], {}):
        assert scan_links(json.dumps(links).encode(), ids) is None, links
    assert scan_links(json.dumps([one]).replace('"source"', '"source": "a", "source"', 1).encode(), ids) is None


_DIGITS = st.text("0123456789", min_size=1, max_size=22).map(lambda d: d.lstrip("0") or "0")
_NUMBERS = st.builds(lambda sign, whole, frac, exp: sign + whole + frac + exp, st.sampled_from(["", "-"]), _DIGITS,
                     st.one_of(st.just(""), st.text("0123456789", min_size=1, max_size=22).map(lambda d: "." + d)),
                     st.one_of(st.just(""), st.builds(lambda e, s, d: e + s + d, st.sampled_from("eE"),
                                                      st.sampled_from(["", "+", "-"]),
                                                      st.text("0123456789", min_size=1, max_size=3))))


@settings(max_examples=examples(2_000))
@given(st.one_of(_NUMBERS, st.floats(-1, 1).map(repr), st.floats(allow_nan=False, allow_infinity=False).map(repr)))
def test_the_scans_numbers_are_every_readers(text):
    """Where the scan reads a number itself, it is the value (and the sign of a zero) that json gives."""
    buf = np.frombuffer(text.encode(), dtype=np.uint8)
    ok, value = _number(buf, 0, buf.size)
    if ok:
        expected = float(json.loads(text))
        assert value == expected and np.signbit(value) == np.signbit(expected), text


@pytest.mark.parametrize("backend", ["numpy", "compiled"])
def test_a_scanned_network_steps_as_the_plain_one(backend):
    text = json.dumps(random_network_data(400, 2_500, seed=4))
    fast, plain = _both(text)
    engines = [Engine(net, backend=backend) for net in (fast, plain)]
    inputs = [u.id for u in plain.units if u.kind == "input"]
    rng = np.random.default_rng(0)
    for _ in range(5):
        values = dict(zip(inputs, rng.uniform(-1, 1, len(inputs)).tolist(), strict=True))
        for engine in engines:
            engine.set_inputs(values)
            engine.step(3)
        assert np.array_equal(engines[0].outputs, engines[1].outputs)
        assert np.array_equal(engines[0].activations, engines[1].activations)
