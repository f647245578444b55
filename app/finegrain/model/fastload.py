"""The fast path of ``parse_network``, and the links as index arrays.

A 100,000-unit network has about a million links; made one by one, the
plain path (``json`` with its hooks, then pydantic, whose number validator is
Python, then the rules, link by link on sets of strings) takes seconds. This
path reads the same bytes with msgspec, validates the units, groups and
behaviors with the real models, and keeps the links as arrays (``LinkList``,
links.py: ``Link`` objects are made only when one is read): a big file's links
are read by one compiled pass (linkscan.py), a small file's, or links the pass
does not take, by msgspec's structs, which check their types, keys and weight
range in C. The rules between links and units are checked on arrays. It only
ever accepts what the plain path accepts: whenever anything is off (a syntax
error, an unknown key, a repeated key, a broken rule, an older version), it
gives up and the plain path runs, so every error keeps its message and its
location.
"""

from __future__ import annotations

import operator
import weakref
from typing import Annotated, Any, Union

import msgspec
import numpy as np
from pydantic import ValidationError

from .links import LinkEnds, LinkList
from .linkscan import colons_outside, scan_links
from .rules import NetworkRuleViolation
from .schema import FORMAT, MAX_LINKS, VERSION, Link, Network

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
    links: Union[msgspec.Raw, msgspec.UnsetType] = msgspec.UNSET  # read by scan_links, else as _LinkIn
    meta: Any = msgspec.UNSET


_DECODER = msgspec.json.Decoder(_DocumentIn)
_LINKS_DECODER = msgspec.json.Decoder(list[_LinkIn])
# From this much text of links, the compiled scan reads them (below, msgspec's structs take less than loading
# the scan's machine code from numba's cache).
SCAN_FROM_BYTES = 1_000_000
_FIELDS = _DocumentIn.__struct_fields__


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
    """``net``'s links as index arrays (a ``LinkList``'s own, else computed once and kept)."""
    if isinstance(net.links, LinkList):
        return net.links.ends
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


def _read_links(text: msgspec.Raw, ids: list[str], scan_from: int) -> tuple[LinkList, int, bool] | None:
    """The links in ``text`` as a ``LinkList`` (ends checked to be units), how many keys their objects have,
    and whether ``scan_links`` read them (then each object had its three keys once); None when a link is not
    valid as msgspec and the ids check it (the plain path then names it)."""
    if len(text) >= scan_from:
        scanned = scan_links(text, ids)
        if scanned is not None:
            return LinkList(ids, *scanned), 3 * scanned[0].size, True
    try:
        links = _LINKS_DECODER.decode(text)
    except (msgspec.DecodeError, msgspec.ValidationError):
        return None
    src = unit_indices(ids, list(map(operator.attrgetter("source"), links)))
    tgt = unit_indices(ids, list(map(operator.attrgetter("target"), links)))
    if src is None or tgt is None:
        return None
    weights = list(map(operator.attrgetter("weight"), links))
    integral = np.fromiter(map(int.__instancecheck__, weights), dtype=bool, count=len(weights))
    meta = {k: link.meta for k, link in enumerate(links) if link.meta is not msgspec.UNSET}
    keys = 3 * len(links) + sum(_keys(m) + 1 for m in meta.values())
    return LinkList(ids, src, tgt, np.array(weights, dtype=np.float64), integral, meta), keys, False


def _link_rules_hold(net: Network, links: LinkList) -> bool:
    """The link rules that ``_read_links`` leaves: no link ends at an input unit, no link twice."""
    ends = links.ends
    is_input = np.fromiter((u.kind == "input" for u in net.units), dtype=bool, count=len(net.units))
    if is_input[ends.target].any():
        return False
    pair = np.sort(ends.source.astype(np.int64) * max(1, len(net.units)) + ends.target)  # (np.unique: slower)
    return not (pair.size and (pair[1:] == pair[:-1]).any())


def fast_parse_network(raw: str | bytes, scan_from: int = SCAN_FROM_BYTES) -> Network | None:
    """The network in ``raw`` if it is a valid current-version network file, else None (the plain path then
    gives the errors, or upgrades an older version). Its links are a ``LinkList``; ``scan_from``: from how
    many bytes of links text ``scan_links`` reads them."""
    if isinstance(raw, str):
        try:
            raw = raw.encode("utf-8")
        except UnicodeEncodeError:
            return None
    try:
        doc = _DECODER.decode(raw)
    except (msgspec.DecodeError, msgspec.ValidationError):
        return None
    if doc.format != FORMAT or type(doc.version) is not int or doc.version != VERSION:
        return None
    if doc.links is msgspec.UNSET:
        return None  # links are required: the plain path says so
    given = {name: getattr(doc, name) for name in _FIELDS if getattr(doc, name) is not msgspec.UNSET}
    given["links"] = []  # checked below, on arrays
    try:
        net = Network.model_validate(given, context={"link_rules": False})
    except (ValidationError, NetworkRuleViolation):
        return None
    read = _read_links(doc.links, [u.id for u in net.units], scan_from)
    if read is None:
        return None
    links, link_keys, scanned = read
    keys = (len(given) + _keys(given.get("meta")) + _listed_keys(given.get("behaviors"), ("meta",))
            + _listed_keys(given.get("groups"), ("meta",))
            + _listed_keys(given.get("units"), ("meta",), shallow=("output",)))
    # The scan checked the keys of each link itself: only the text around the links needs counting.
    colons = colons_outside(raw, doc.links) if scanned else None
    if colons is None:
        colons, keys = _key_colons(raw), keys + link_keys
    if colons is None or keys != colons:
        return None  # a key repeated in an object (or a string that starts with a colon)
    if len(links) > MAX_LINKS or not _link_rules_hold(net, links):
        return None
    net.__dict__["links"] = links  # the field was given (and validated, as arrays)
    return net
