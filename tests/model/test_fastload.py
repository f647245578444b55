"""The fast path of ``parse_network`` agrees with the plain one: the same network (objects, fields set), the
same compiled arrays, and on any text that it does not take, the plain path's result and errors."""

from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from finegrain.build.random_network import random_network_data
from finegrain.engine import compile_network
from finegrain.model import Network, NetworkError, dump_network, link_ends, parse_network, plain_parse_network
from finegrain.model.fastload import SCAN_FROM_BYTES, fast_parse_network, unit_indices
from finegrain.model.links import LinkList
from tests.strategies import examples, networks

NETWORKS = Path(__file__).resolve().parents[2] / "networks"
SHIPPED = sorted(NETWORKS.glob("*.json"))


def _same_arrays(a, b, path="compiled") -> None:
    """Every array, number and tuple of two compiled networks equal (their ``network`` aside)."""
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            if f.name not in ("network", "kernel_cache"):
                _same_arrays(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True), path
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            _same_arrays(x, y, f"{path}[{k}]")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _same_arrays(a[k], b[k], f"{path}[{k}]")
    else:
        assert a == b or (a != a and b != b), path


# Both ways of reading the links: msgspec's structs (small files) and the compiled scan (big ones, here forced).
READERS = pytest.mark.parametrize("scan_from", [SCAN_FROM_BYTES, 0], ids=["structs", "scan"])


def _agree(text: str | bytes, scan_from: int = SCAN_FROM_BYTES) -> None:
    fast = fast_parse_network(text, scan_from=scan_from)
    plain = plain_parse_network(text)
    assert fast is not None, "the fast path refused a valid network"
    assert isinstance(fast.links, LinkList)
    assert fast == plain and plain == fast
    assert fast.model_dump(mode="json", exclude_unset=True) == plain.model_dump(mode="json", exclude_unset=True)
    assert dump_network(fast) == dump_network(plain)
    for a, b in zip(fast.links, plain.links, strict=True):
        assert type(a) is type(b) and a.model_fields_set == b.model_fields_set and a.__dict__ == b.__dict__
        assert type(a.weight) is type(b.weight)  # an int stays an int
    for arbitration in ("fusion", "priority") if (plain.meta or {}).get("arbitration") else ("fusion",):
        _same_arrays(compile_network(fast, arbitration=arbitration), compile_network(plain, arbitration=arbitration))


@READERS
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_the_fast_path_takes_each_shipped_network_and_agrees(path, scan_from):
    _agree(path.read_bytes(), scan_from)


@READERS
def test_a_generated_network_compact_and_indented(scan_from):
    data = random_network_data(600, 3_000, seed=3)
    _agree(json.dumps(data), scan_from)
    _agree(json.dumps(data, indent=2).encode(), scan_from)


@settings(max_examples=examples(100))
@given(networks(), st.booleans(), st.sampled_from([SCAN_FROM_BYTES, 0]))
def test_random_networks_agree(data, indent, scan_from):
    _agree(json.dumps(data, indent=2 if indent else None, ensure_ascii=False), scan_from)


def test_links_with_meta_ints_and_odd_spacing_agree():
    """What the scan does not read (meta, a key order of its own) goes to the structs; ints stay ints."""
    data = _paper()
    links = data["links"]
    links[0] = {"weight": 1, "target": links[0]["target"], "source": links[0]["source"]}
    links[1] = {**links[1], "weight": -1}
    links[2] = {**links[2], "weight": 0}
    text = json.dumps(data, indent=2).replace('"weight": 0,', '"weight" :\t-0 ,')
    _agree(text, 0)
    links[3] = {**links[3], "meta": {"why": [1, {"a": None}]}}
    links[4] = {**links[4], "meta": None}
    _agree(json.dumps(data), 0)


def _paper() -> dict:
    return json.loads((NETWORKS / "paper.json").read_text())


def _parse(text: str | bytes, scan_from: int) -> Network:
    return fast_parse_network(text, scan_from=scan_from) or plain_parse_network(text)


def _errors(text: str | bytes) -> str:
    with pytest.raises(NetworkError) as plain:
        plain_parse_network(text)
    for scan_from in (SCAN_FROM_BYTES, 0):
        with pytest.raises(NetworkError) as err:
            _parse(text, scan_from)
        assert str(err.value) == str(plain.value)
    return str(plain.value)


def _replace_first(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


def test_what_the_fast_path_refuses_gets_the_plain_paths_errors():
    text = json.dumps(_paper(), indent=2)
    data = _paper()
    n = len(data["links"])
    last = data["links"][-1]
    assert "appears twice" in _errors(_replace_first(text, '"weight": ', '"weight": 0.5, "weight": '))
    assert "NaN is not a number" in _errors(_replace_first(text, '"weight": ', '"weight": NaN, "x": '))
    assert "links[0].weight" in _errors(json.dumps({**data, "links": [{**data["links"][0], "weight": "0.5"}]}))
    assert "links[0].weight" in _errors(json.dumps({**data, "links": [{**data["links"][0], "weight": True}]}))
    assert "links[0].weight" in _errors(json.dumps({**data, "links": [{**data["links"][0], "weight": 1.5}]}))
    assert "links[0].colour: unknown field" in _errors(
        json.dumps({**data, "links": [{**data["links"][0], "colour": 1}]}))
    bad = {**data, "links": data["links"] + [{"source": last["source"], "target": "x", "weight": 1}]}
    assert f"links[{n}].target: no unit has the id 'x'" in _errors(json.dumps(bad))
    again = {**data, "links": data["links"] + [dict(last)]}
    assert f"links[{n}]: links[{n - 1}] already links" in _errors(json.dumps(again))
    an_input = next(u["id"] for u in data["units"] if u.get("kind") == "input")
    into_input = {**data, "links": data["links"] + [{"source": last["source"], "target": an_input, "weight": 1}]}
    assert "is an input unit" in _errors(json.dumps(into_input))
    assert "units[1].id" in _errors(json.dumps({**data, "units": [data["units"][0]] * 2 + data["units"][2:]}))
    assert "the file is empty" in _errors(b"  ")
    # What the scan reads itself: a key twice or missing, an end that is no unit, a weight out of range or
    # not a number, too many digits for its own reading.
    assert "appears twice" in _errors(_replace_first(text, '"source": ', '"source": "x", "source": '))
    assert "links[0].weight: required field" in _errors(json.dumps(
        {**data, "links": [{"source": last["source"], "target": last["target"]}]}))
    assert "links[0].source: no unit has the id 'nobody'" in _errors(json.dumps(
        {**data, "links": [{**data["links"][0], "source": "nobody"}]}))
    for weight in ("1.0000001", "-2", "1e1", "null", '"1"', "true", "[1]", "{}"):
        bad = _replace_first(text, f'"weight": {json.dumps(data["links"][0]["weight"])}', f'"weight": {weight}')
        assert "links[0].weight" in _errors(bad)
    assert "links[0].weight" in _errors(_replace_first(
        text, f'"weight": {json.dumps(data["links"][0]["weight"])}', '"weight": 1.00000000000000000000001e1'))


def test_texts_the_fast_path_declines_but_the_plain_one_takes():
    data = _paper()
    escaped = json.dumps({**data, "name": 'a "quoted" name'})  # escapes: the key count cannot be trusted
    colon = json.dumps({**data, "description": ":-) starts with a colon"})
    for text in (escaped, colon):
        assert fast_parse_network(text) is None and fast_parse_network(text, scan_from=0) is None
        assert parse_network(text) == plain_parse_network(text)
    # An escape inside the links: the scan declines, and so does the count of keys.
    quoted = json.dumps({**data, "links": [{**data["links"][0], "meta": {"n": 'a "b"'}}] + data["links"][1:]})
    assert fast_parse_network(quoted, scan_from=0) is None
    assert _parse(quoted, 0) == plain_parse_network(quoted)


@functools.cache
def _small_text(seed: int, indent: int | None) -> bytes:
    return json.dumps(random_network_data(150, 400, seed=seed), indent=indent).encode()


@settings(max_examples=examples(300))
@given(st.data())
def test_a_mutated_file_gives_the_same_network_or_the_same_errors(data):
    """One to three bytes of a small network's text replaced, inserted or deleted: both paths agree."""
    text = _small_text(data.draw(st.integers(0, 3)), data.draw(st.sampled_from([None, 1])))
    scan_from = data.draw(st.sampled_from([SCAN_FROM_BYTES, 0]))
    for _ in range(data.draw(st.integers(1, 3))):
        at = data.draw(st.integers(0, len(text)))
        piece = data.draw(st.sampled_from([b'"', b":", b",", b"{", b"}", b"[", b"]", b"1", b"-", b"e", b".",
                                           b"NaN", b"true", b"null", b" ", b"\\", b"x", b"\xff", b"0"]))
        cut = data.draw(st.integers(0, 2))
        text = text[:at] + piece + text[at + cut:]
    try:
        plain = plain_parse_network(text)
    except NetworkError as err:
        with pytest.raises(NetworkError) as fast_err:
            _parse(text, scan_from)
        assert str(fast_err.value) == str(err)
    else:
        fast = _parse(text, scan_from)
        assert fast == plain and dump_network(fast) == dump_network(plain)


def test_unit_indices_find_each_name_or_none():
    ids = ["a", "b", "c:1", "d"]
    assert unit_indices(ids, ["d", "a", "a", "c:1"]).tolist() == [3, 0, 0, 2]
    assert unit_indices(ids, ["a", "e"]) is None
    assert unit_indices(ids, ["a\0b"]) is None
    assert unit_indices(ids, []).tolist() == []
    assert unit_indices([], ["a"]) is None


def test_link_ends_follow_the_links():
    net = plain_parse_network(json.dumps(_paper()))
    ends = link_ends(net)
    index = net.unit_index()
    assert ends.source.tolist() == [index[link.source] for link in net.links]
    assert ends.target.tolist() == [index[link.target] for link in net.links]
    assert ends.weight.tolist() == [link.weight for link in net.links]
    assert link_ends(net) is ends  # kept
