"""The fast path of ``parse_network``, and the links as index arrays.

A 100,000-unit network has about a million links; made one by one, the
plain path (``json`` with its hooks, then pydantic, whose number validator is
Python, then the rules, link by link on sets of strings) takes seconds. This
path reads the same bytes with msgspec, which checks the links' types, keys
and weight range in C, makes the ``Link`` objects with a validator that trusts
those checks, validates everything else with the real models, and checks the
rules between links on arrays. It only ever accepts what the plain path
accepts: whenever anything is off (a syntax error, an unknown key, a repeated
key, a broken rule, an older version), it gives up and the plain path runs,
so every error keeps its message and its location.
"""

from __future__ import annotations

import operator
import weakref
from dataclasses import dataclass
from typing import Annotated, Any, Union, cast

import msgspec
import numpy as np
from pydantic import ValidationError
from pydantic_core import CoreSchema, SchemaValidator

from .rules import NetworkRuleViolation
from .schema import FORMAT, VERSION, Link, Network

_RANGE = msgspec.Meta(ge=-1, le=1)


class _LinkIn(msgspec.Struct, forbid_unknown_fields=True):
    """A link as msgspec checks it: the same types and range as ``Link`` (bools are no numbers, strings are
    no numbers, NaN is no JSON). Ids are checked against the units afterwards."""

    source: str
    target: str
    weight: Union[Annotated[int, _RANGE], Annotated[float, _RANGE]]
    meta: Union[dict, None, msgspec.UnsetType] = msgspec.UNSET


class _DocumentIn(msgspec.Struct, forbid_unknown_fields=True):
    """A network file's top level: the links typed, the rest left to the pydantic models."""

    format: Any = msgspec.UNSET
    version: Any = msgspec.UNSET
    name: Any = msgspec.UNSET
    description: Any = msgspec.UNSET
    behaviors: Any = msgspec.UNSET
    groups: Any = msgspec.UNSET
    units: Any = msgspec.UNSET
    links: Union[list[_LinkIn], msgspec.UnsetType] = msgspec.UNSET
    meta: Any = msgspec.UNSET


_DECODER = msgspec.json.Decoder(_DocumentIn)
_FIELDS = _DocumentIn.__struct_fields__


def _trusted_link_validator() -> SchemaValidator:
    """``Link``'s own core schema with the checks msgspec made taken out: it makes ``Link`` objects exactly
    as ``Link.model_validate`` does (fields set, defaults), without a Python call per weight."""
    schema: dict[str, Any] = dict(Link.__pydantic_core_schema__)
    fields = dict(schema["schema"]["fields"])
    for name, kind in (("source", "str"), ("target", "str"), ("weight", "any")):
        fields[name] = {**fields[name], "schema": {"type": kind}}
    schema["schema"] = {**schema["schema"], "fields": fields}
    schema.pop("ref", None)  # not a reference to the real one
    # pydantic-core would reuse the class's own validator for a schema of a complete model class: for the
    # time it builds this one, the class says it is not complete.
    Link.__pydantic_complete__ = False
    try:
        return SchemaValidator(cast(CoreSchema, {"type": "list", "items_schema": schema}))
    finally:
        Link.__pydantic_complete__ = True


_TRUSTED_LINKS = _trusted_link_validator()


def _keys(value: Any) -> int:
    """How many keys the objects in a JSON value have, all the way down."""
    if isinstance(value, dict):
        return len(value) + sum(_keys(v) for v in value.values())
    if isinstance(value, list):
        return sum(_keys(v) for v in value)
    return 0


def _listed_keys(items: Any, nested: tuple[str, ...], shallow: tuple[str, ...] = ()) -> int:
    """Keys of a list of objects, of the objects in their ``nested`` fields, and of their ``shallow`` fields
    (an output function: an object of numbers). These are all the places where a valid network has objects;
    an object elsewhere is refused by the models, so it need not be counted."""
    if not isinstance(items, list) or not all(isinstance(o, dict) for o in items):
        return 0  # the models refuse it
    total = sum(map(len, items))
    for name in nested:
        total += sum(_keys(o[name]) for o in items if name in o)
    for name in shallow:
        total += sum(len(o[name]) for o in items if isinstance(o.get(name), dict))
    return total


def _key_colons(raw: bytes) -> int | None:
    """An upper bound on the keys in the JSON text: colons just after a string (spaces aside). It is exact
    unless a string starts with a colon, and the count of decoded keys can only reach it when no object
    repeats a key. None when the text has escapes (a quote inside a string would fool the count)."""
    if b"\\" in raw:
        return None
    direct = raw.count(b'":')
    if raw.count(b":") == direct:
        return direct
    return raw.translate(None, b" \t\r\n").count(b'":')


@dataclass(frozen=True)
class LinkEnds:
    """The links of a network as arrays: unit index of each link's source and target, and its weight."""

    source: np.ndarray
    target: np.ndarray
    weight: np.ndarray


# The link arrays of networks that have them, by id(network); dropped with the network. (Not a private
# attribute: pydantic compares those in ``==``, and these would make two equal networks differ.)
_LINK_ENDS: dict[int, tuple[list[Link], LinkEnds]] = {}


def _remember(net: Network, ends: LinkEnds) -> None:
    key = id(net)
    _LINK_ENDS[key] = (net.links, ends)
    weakref.finalize(net, _LINK_ENDS.pop, key, None)


def unit_indices(ids: list[str], names: list[str]) -> np.ndarray | None:
    """The index in ``ids`` (distinct) of each of ``names``, or None if one is not there.

    By string hashes on sorted arrays, then a check that each name equals the id found: a dict lookup per
    name costs several times more, as the million strings of a big network's links miss the caches."""
    if not names:
        return np.zeros(0, dtype=np.intp)
    hashes = np.fromiter(map(hash, ids), dtype=np.int64, count=len(ids))
    order = np.argsort(hashes, kind="stable")
    sorted_hashes = hashes[order]
    if ids and np.any(sorted_hashes[1:] == sorted_hashes[:-1]):  # two ids with one hash: look them up
        index = {u: i for i, u in enumerate(ids)}
        try:
            return np.fromiter(map(index.__getitem__, names), dtype=np.intp, count=len(names))
        except KeyError:
            return None
    wanted = np.fromiter(map(hash, names), dtype=np.int64, count=len(names))
    at = np.searchsorted(sorted_hashes, wanted)
    np.minimum(at, len(ids) - 1, out=at)
    if not ids or not np.array_equal(sorted_hashes[at], wanted):
        return None
    found = order[at]
    # Each name is the id found: one comparison of the joined texts (ids have no NUL; a name with one makes
    # its text longer, so unequal), in C instead of one per name.
    if "\0".join(np.asarray(ids, dtype=object)[found].tolist()) != "\0".join(names):
        return None
    return found.astype(np.intp, copy=False)


def link_ends(net: Network) -> LinkEnds:
    """``net``'s links as index arrays (kept from the fast load, else computed once and kept)."""
    kept = _LINK_ENDS.get(id(net))
    if kept is not None and kept[0] is net.links and len(kept[0]) == kept[1].source.size:
        return kept[1]
    ids = [u.id for u in net.units]
    src = unit_indices(ids, [link.source for link in net.links])
    tgt = unit_indices(ids, [link.target for link in net.links])
    assert src is not None and tgt is not None  # a Network's links end at its units
    ends = LinkEnds(src, tgt, np.fromiter((link.weight for link in net.links), dtype=np.float64,
                                          count=len(net.links)))
    _remember(net, ends)
    return ends


def _links_valid(net: Network, links: list[_LinkIn]) -> LinkEnds | None:
    """The link rules (ends are units, no link ends at an input unit, no link twice) on arrays, and the
    arrays; None when one is broken (the plain path then names it)."""
    ids = [u.id for u in net.units]  # distinct: the network's validator checked that
    src = unit_indices(ids, list(map(operator.attrgetter("source"), links)))
    tgt = unit_indices(ids, list(map(operator.attrgetter("target"), links)))
    if src is None or tgt is None:
        return None
    is_input = np.fromiter((u.kind == "input" for u in net.units), dtype=bool, count=len(ids))
    if is_input[tgt].any():
        return None
    pair = np.sort(src.astype(np.int64) * max(1, len(ids)) + tgt)  # (np.unique hashes: slower)
    if pair.size and (pair[1:] == pair[:-1]).any():
        return None
    weight = np.fromiter(map(operator.attrgetter("weight"), links), dtype=np.float64, count=len(links))
    return LinkEnds(src, tgt, weight)


def fast_parse_network(raw: str | bytes) -> Network | None:
    """The network in ``raw`` if it is a valid current-version network file, else None (the plain path then
    gives the errors, or upgrades an older version)."""
    if isinstance(raw, str):
        try:
            raw = raw.encode("utf-8")
        except UnicodeEncodeError:
            return None
    colons = _key_colons(raw)
    if colons is None:
        return None
    try:
        doc = _DECODER.decode(raw)
    except (msgspec.DecodeError, msgspec.ValidationError):
        return None
    if doc.format != FORMAT or type(doc.version) is not int or doc.version != VERSION:
        return None
    links = [] if doc.links is msgspec.UNSET else doc.links
    given = {name: getattr(doc, name) for name in _FIELDS if getattr(doc, name) is not msgspec.UNSET}
    keys = (len(given) + _keys(given.get("meta")) + _listed_keys(given.get("behaviors"), ("meta",))
            + _listed_keys(given.get("groups"), ("meta",))
            + _listed_keys(given.get("units"), ("meta",), shallow=("output",))
            + 3 * len(links) + sum(_keys(link.meta) + 1 for link in links if link.meta is not msgspec.UNSET))
    if keys != colons:
        return None  # a key repeated in an object (or a string that starts with a colon)
    if "links" in given:
        given["links"] = _TRUSTED_LINKS.validate_python(msgspec.to_builtins(links))
    try:
        net = Network.model_validate(given, context={"link_rules": False})
    except (ValidationError, NetworkRuleViolation):
        return None
    ends = _links_valid(net, links)
    if ends is None:
        return None
    _remember(net, ends)
    return net
