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

from app.build.random_network import random_network_data
from app.engine import compile_network
from app.model import NetworkError, link_ends, parse_network, plain_parse_network
from app.model.fastload import fast_parse_network, unit_indices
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


def _agree(text: str | bytes) -> None:
    fast = fast_parse_network(text)
    plain = plain_parse_network(text)
    assert fast is not None, "the fast path refused a valid network"
    assert fast == plain
    assert fast.model_dump(mode="json", exclude_unset=True) == plain.model_dump(mode="json", exclude_unset=True)
    for a, b in zip(fast.links, plain.links, strict=True):
        assert type(a) is type(b) and a.model_fields_set == b.model_fields_set and a.__dict__ == b.__dict__
        assert type(a.weight) is type(b.weight)  # an int stays an int
    for arbitration in ("fusion", "priority") if (plain.meta or {}).get("arbitration") else ("fusion",):
        _same_arrays(compile_network(fast, arbitration=arbitration), compile_network(plain, arbitration=arbitration))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_the_fast_path_takes_each_shipped_network_and_agrees(path):
    _agree(path.read_bytes())


def test_a_generated_network_compact_and_indented():
    data = random_network_data(600, 3_000, seed=3)
    _agree(json.dumps(data))
    _agree(json.dumps(data, indent=2).encode())


@settings(max_examples=examples(100))
@given(networks(), st.booleans())
def test_random_networks_agree(data, indent):
    _agree(json.dumps(data, indent=2 if indent else None, ensure_ascii=False))


def _paper() -> dict:
    return json.loads((NETWORKS / "paper.json").read_text())


def _errors(text: str | bytes) -> str:
    with pytest.raises(NetworkError) as err:
        parse_network(text)
    with pytest.raises(NetworkError) as plain:
        plain_parse_network(text)
    assert str(err.value) == str(plain.value)
    return str(err.value)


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


def test_texts_the_fast_path_declines_but_the_plain_one_takes():
    data = _paper()
    escaped = json.dumps({**data, "name": 'a "quoted" name'})  # escapes: the key count cannot be trusted
    colon = json.dumps({**data, "description": ":-) starts with a colon"})
    for text in (escaped, colon):
        assert fast_parse_network(text) is None
        assert parse_network(text) == plain_parse_network(text)


@functools.cache
def _small_text(seed: int, indent: int | None) -> bytes:
    return json.dumps(random_network_data(150, 400, seed=seed), indent=indent).encode()


@settings(max_examples=examples(300))
@given(st.data())
def test_a_mutated_file_gives_the_same_network_or_the_same_errors(data):
    """One to three bytes of a small network's text replaced, inserted or deleted: both paths agree."""
    text = _small_text(data.draw(st.integers(0, 3)), data.draw(st.sampled_from([None, 1])))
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
            parse_network(text)
        assert str(fast_err.value) == str(err)
    else:
        assert parse_network(text) == plain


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
