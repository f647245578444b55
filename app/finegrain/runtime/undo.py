"""The undo log: each accepted change as its edits, a one-line description and the difference it made.

An entry keeps only what changed (the objects removed and inserted at each
place of each list, and any other field's old and new value) as compact JSON
text, not whole networks: applying it backwards undoes the change exactly,
forwards redoes it. The log is bounded by entries and by bytes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from difflib import SequenceMatcher
from functools import cached_property
from typing import Any

from finegrain.model import Network

Data = dict[str, Any]
_MISSING = "\0"  # a field the network does not have


def _text(value: Any) -> str:
    return json.dumps(value, separators=(",", ":"), ensure_ascii=False)


@dataclass(frozen=True)
class Splice:
    """Items ``old`` at ``at_old`` of list ``key`` became ``new`` at ``at_new``."""

    key: str
    at_old: int
    at_new: int
    old: tuple[str, ...]
    new: tuple[str, ...]


@dataclass(frozen=True)
class FieldChange:
    key: str
    old: str  # JSON text, or _MISSING
    new: str


@dataclass(frozen=True)
class Change:
    """The difference between two networks' data: undo it with ``backward``, redo it with ``forward``."""

    splices: tuple[Splice, ...]
    fields: tuple[FieldChange, ...]

    @cached_property
    def bytes(self) -> int:
        return sum(len(t) for s in self.splices for t in (*s.old, *s.new)) + \
            sum(len(f.old) + len(f.new) for f in self.fields)

    def forward(self, data: Data) -> Data:
        return self._run(data, backward=False)

    def backward(self, data: Data) -> Data:
        return self._run(data, backward=True)

    def _run(self, data: Data, backward: bool) -> Data:
        out = dict(data)
        for f in self.fields:
            value = f.old if backward else f.new
            if value == _MISSING:
                out.pop(f.key, None)
            else:
                out[f.key] = json.loads(value)
        lists: dict[str, list[Any]] = {}
        # From the end of each list, so that earlier positions stay where they were.
        for s in sorted(self.splices, key=lambda s: s.at_new if backward else s.at_old, reverse=True):
            items = lists.setdefault(s.key, list(out.get(s.key, [])))
            at, gone, come = (s.at_new, s.new, s.old) if backward else (s.at_old, s.old, s.new)
            items[at:at + len(gone)] = [json.loads(t) for t in come]
        out.update(lists)
        return out


def difference(old: Data, new: Data) -> Change:
    """What changed from ``old`` to ``new`` (plain network data), list item by list item."""
    splices: list[Splice] = []
    fields: list[FieldChange] = []
    for key in dict.fromkeys([*old, *new]):
        a, b = old.get(key, _MISSING), new.get(key, _MISSING)
        if isinstance(a, list) and isinstance(b, list):
            if a != b:
                splices.extend(_list_splices(key, a, b))
            continue
        if a != b:
            fields.append(FieldChange(key, a if a is _MISSING else _text(a), b if b is _MISSING else _text(b)))
    return Change(tuple(splices), tuple(fields))


def _list_splices(key: str, a: list[Any], b: list[Any]) -> list[Splice]:
    # Trim what is equal at both ends first: most edits touch a few items of long lists.
    lo, n = 0, min(len(a), len(b))
    while lo < n and a[lo] == b[lo]:
        lo += 1
    hi = 0
    while hi < n - lo and a[len(a) - 1 - hi] == b[len(b) - 1 - hi]:
        hi += 1
    ta = [_text(x) for x in a[lo:len(a) - hi]]
    tb = [_text(x) for x in b[lo:len(b) - hi]]
    ops = SequenceMatcher(None, ta, tb, autojunk=False).get_opcodes()
    return [Splice(key, lo + i1, lo + j1, tuple(ta[i1:i2]), tuple(tb[j1:j2]))
            for tag, i1, i2, j1, j2 in ops if tag != "equal"]


def _objects(net: Network) -> int:
    return len(net.units) + len(net.links) + len(net.groups) + len(net.behaviors)


SWAP_OBJECTS = 20_000  # an import of a network this big (or away from one) keeps both whole (``Swap``)
_MEMORY_PER_OBJECT = 1_100  # bytes a loaded object takes (tracemalloc: 620 KB for the paper's 554)


def big_swap(old: Network, new: Network) -> bool:
    """Whether replacing ``old`` by ``new`` is best kept as a ``Swap``: a difference of that size takes
    seconds to find and to apply (and is all of both networks when they are unrelated)."""
    return max(_objects(old), _objects(new)) >= SWAP_OBJECTS


@dataclass(frozen=True)
class Swap:
    """One big network replaced by another (an import): both kept as the objects they are, since networks are
    never changed in place, so undo and redo cost no difference and no validation. Counted at what the objects
    take in memory, so the log's byte bound holds few of them (the newest entry always stays)."""

    old: Network
    new: Network

    @cached_property
    def bytes(self) -> int:
        return _MEMORY_PER_OBJECT * (_objects(self.old) + _objects(self.new))


@dataclass(frozen=True)
class Entry:
    """One accepted change: what it did in words and in data."""

    text: str
    ops: tuple[str, ...]
    change: Change | Swap


class UndoLog:
    """Undo and redo stacks of ``Entry``, bounded by ``depth`` entries and ``max_bytes`` of change data."""

    def __init__(self, depth: int = 10_000, max_bytes: int = 64 * 1024 * 1024):
        self.depth, self.max_bytes = depth, max_bytes
        self.undo: list[Entry] = []
        self.redo: list[Entry] = []

    def record(self, entry: Entry) -> None:
        self.undo.append(entry)
        self.redo.clear()
        total = self.bytes
        # The newest entry stays even when it alone is over the bound: what was just done can be undone.
        while len(self.undo) > 1 and (len(self.undo) > self.depth or total > self.max_bytes):
            total -= self.undo.pop(0).change.bytes

    @property
    def bytes(self) -> int:
        return sum(e.change.bytes for e in (*self.undo, *self.redo))

    def history(self, last: int | None = None) -> dict[str, list[dict[str, Any]]]:
        """The entries newest first: what undo and redo would do next."""
        def rows(entries: list[Entry]) -> list[dict[str, Any]]:
            picked = entries[::-1] if last is None else entries[::-1][:last]
            return [{"text": e.text, "ops": list(e.ops)} for e in picked]
        return {"undo": rows(self.undo), "redo": rows(self.redo)}
