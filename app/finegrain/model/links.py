"""A network's links kept as arrays, made into ``Link`` objects only when one is read.

A loaded 100,000-unit network has about a million links; as pydantic objects they take a second to make
and most of its memory, while compiling it only needs three arrays. ``LinkList`` is the ``links`` of a
network read by the fast path (``fastload.py``): a read-only sequence that behaves as the list of ``Link``
objects the plain path makes (items, slices, iteration, ``==`` with a list or another ``LinkList``, dumps
with the same fields set), and that hands its arrays (``ends``) to the compiler. A ``Link`` once read is
kept, so reading the same item twice gives the same object.
"""

from __future__ import annotations

import operator
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, cast, overload

import numpy as np
from pydantic_core import CoreSchema, SchemaValidator

from .schema import Link


@dataclass(frozen=True)
class LinkEnds:
    """The links of a network as arrays: unit index of each link's source and target, and its weight."""

    source: np.ndarray
    target: np.ndarray
    weight: np.ndarray


def trusted_link_schema() -> dict[str, Any]:
    """``Link``'s own core schema with the checks of its ends and weight taken out (the caller made them):
    it makes ``Link`` objects exactly as ``Link.model_validate`` does (fields set, defaults)."""
    schema: dict[str, Any] = dict(Link.__pydantic_core_schema__)
    fields = dict(schema["schema"]["fields"])
    for name, kind in (("source", "str"), ("target", "str"), ("weight", "any")):
        fields[name] = {**fields[name], "schema": {"type": kind}}
    schema["schema"] = {**schema["schema"], "fields": fields}
    schema.pop("ref", None)  # not a reference to the real one
    return schema


def trusted_validator(schema: dict[str, Any]) -> SchemaValidator:
    # pydantic-core would reuse the class's own validator for a schema of a complete model class: for the
    # time it builds this one, the class says it is not complete.
    Link.__pydantic_complete__ = False
    try:
        return SchemaValidator(cast(CoreSchema, schema))
    finally:
        Link.__pydantic_complete__ = True


_TRUSTED_LINK = trusted_validator(trusted_link_schema())
_NOT_MADE = None


class LinkList(Sequence[Link]):
    """Links ``k`` from ``ids[source[k]]`` to ``ids[target[k]]`` with ``weight[k]`` (an int where
    ``integral[k]``, as in the file) and, where the file gave one, ``meta[k]`` (``None`` included)."""

    __slots__ = ("_ids", "_source", "_target", "_weight", "_integral", "_meta", "_made", "__weakref__")

    def __init__(self, ids: Sequence[str], source: np.ndarray, target: np.ndarray, weight: np.ndarray,
                 integral: np.ndarray, meta: dict[int, Any] | None = None):
        n = source.size
        if not (target.size == weight.size == integral.size == n):
            raise ValueError("a LinkList's arrays must have one length")
        for a in (source, target, weight, integral):
            a.flags.writeable = False  # shared with compiled networks: never changed
        self._ids = ids
        self._source, self._target, self._weight, self._integral = source, target, weight, integral
        self._meta = dict(meta or {})
        self._made: list[Link | None] = [_NOT_MADE] * n

    @property
    def ends(self) -> LinkEnds:
        return LinkEnds(self._source, self._target, self._weight)

    def __len__(self) -> int:
        return self._source.size

    def _fields(self, k: int) -> dict[str, Any]:
        w = self._weight[k]
        fields: dict[str, Any] = {"source": self._ids[self._source[k]], "target": self._ids[self._target[k]],
                                  "weight": int(w) if self._integral[k] else float(w)}
        if k in self._meta:
            fields["meta"] = self._meta[k]
        return fields

    def _item(self, k: int) -> Link:
        link = self._made[k]
        if link is None:
            link = self._made[k] = _TRUSTED_LINK.validate_python(self._fields(k))
        return link

    @overload
    def __getitem__(self, k: int) -> Link: ...

    @overload
    def __getitem__(self, k: slice) -> list[Link]: ...

    def __getitem__(self, k: int | slice) -> Link | list[Link]:
        if isinstance(k, slice):
            return [self._item(i) for i in range(*k.indices(len(self)))]
        n = len(self)
        i = operator.index(k)  # a TypeError for what is not an index, as a list's
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError("link index out of range")
        return self._item(i)

    def __iter__(self) -> Iterator[Link]:
        return map(self._item, range(len(self)))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, LinkList):
            if len(self) != len(other):
                return False
            same_ids = self._ids is other._ids or list(self._ids) == list(other._ids)
            if same_ids:
                return (np.array_equal(self._source, other._source) and np.array_equal(self._target, other._target)
                        and np.array_equal(self._weight, other._weight) and self._given_meta() == other._given_meta())
            return list(self) == list(other)
        if isinstance(other, list):
            return len(self) == len(other) and all(a == b for a, b in zip(self, other, strict=True))
        return NotImplemented

    def _given_meta(self) -> dict[int, Any]:
        return {k: v for k, v in self._meta.items() if v is not None}  # meta None equals no meta, as in Link

    __hash__ = None  # type: ignore[assignment]  # as a list's

    def __repr__(self) -> str:
        return repr(list(self))

    def __reduce__(self) -> tuple[Any, ...]:
        return (LinkList, (list(self._ids), self._source, self._target, self._weight, self._integral, self._meta))

    def dump(self, mode: str, exclude_unset: bool, exclude_none: bool, exclude_defaults: bool) -> list[Any]:
        """What ``model_dump`` of each ``Link`` gives with these options, without making the objects."""
        ids = np.asarray(self._ids, dtype=object)
        weights = self._weight.tolist()
        for k in np.flatnonzero(self._integral).tolist():
            weights[k] = int(weights[k])
        out: list[Any] = [{"source": s, "target": t, "weight": w} for s, t, w in
                          zip(ids[self._source].tolist(), ids[self._target].tolist(), weights, strict=True)]
        if not (exclude_unset or exclude_none or exclude_defaults):
            for d in out:
                d["meta"] = None
        for k in self._meta:  # the few links with meta: as pydantic dumps them
            out[k] = self._item(k).model_dump(mode=mode, exclude_unset=exclude_unset, exclude_none=exclude_none,
                                              exclude_defaults=exclude_defaults)
        return out
