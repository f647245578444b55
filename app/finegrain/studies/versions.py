"""Versions of a network: content-addressed canonical JSON, and the difference between two networks.

A version's id is the SHA-256 of its canonical text (the network's data with sorted keys and no spaces), so
the same network always has the same id, whoever stored it and whenever; twelve hex digits are its short form.
The store keeps the network's file text as written (``dump_network``), so an exported version is the file.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

from finegrain.model import Network, network_to_data

SHORT = 12  # hex digits of an id shown to users (and accepted as a prefix)
KINDS = ("behaviors", "groups", "units", "links")


def canonical_text(network: Network) -> str:
    """The network's data as compact JSON with sorted keys: what a version's id hashes."""
    return json.dumps(network_to_data(network), sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                      allow_nan=False)


def version_id(network: Network) -> str:
    return hashlib.sha256(canonical_text(network).encode()).hexdigest()


@dataclass(frozen=True)
class Version:
    """One stored network: ``id`` (its hash), ``parent`` (the version it was made from, or None), ``message``,
    ``created`` (Unix time), ``names`` (what users named it)."""

    id: str
    parent: str | None
    message: str
    created: float
    names: tuple[str, ...] = ()

    @property
    def short(self) -> str:
        return self.id[:SHORT]

    def as_dict(self) -> dict[str, Any]:
        return {"id": self.id, "short": self.short, "parent": self.parent, "message": self.message,
                "created": self.created, "names": list(self.names)}


@dataclass(frozen=True)
class Changed:
    """An object of both networks whose fields differ: ``fields`` maps each field to (in a, in b)."""

    id: str
    fields: dict[str, tuple[Any, Any]]


@dataclass(frozen=True)
class KindDiff:
    added: tuple[str, ...] = ()
    removed: tuple[str, ...] = ()
    changed: tuple[Changed, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.added or self.removed or self.changed)


@dataclass(frozen=True)
class NetworkDiff:
    """What turns network a into network b, per kind of object (links named ``source -> target``), and the
    network's own fields (name, description, meta) that changed."""

    behaviors: KindDiff = KindDiff()
    groups: KindDiff = KindDiff()
    units: KindDiff = KindDiff()
    links: KindDiff = KindDiff()
    network: dict[str, tuple[Any, Any]] = field(default_factory=dict)

    @property
    def empty(self) -> bool:
        return not (any(getattr(self, k) for k in KINDS) or self.network)

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"empty": self.empty, "network": {k: list(v) for k, v in self.network.items()}}
        for kind in KINDS:
            d: KindDiff = getattr(self, kind)
            out[kind] = {"added": list(d.added), "removed": list(d.removed),
                         "changed": [{"id": c.id, "fields": {f: list(v) for f, v in c.fields.items()}}
                                     for c in d.changed]}
        return out

    def lines(self) -> list[str]:
        """One line per difference, for a terminal."""
        out = [f"network {k}: {a!r} -> {b!r}" for k, (a, b) in self.network.items()]
        for kind in KINDS:
            d: KindDiff = getattr(self, kind)
            out += [f"+ {kind[:-1]} {i}" for i in d.added]
            out += [f"- {kind[:-1]} {i}" for i in d.removed]
            for c in d.changed:
                out.append(f"~ {kind[:-1]} {c.id}: " + ", ".join(f"{f} {a!r} -> {b!r}" for f, (a, b) in
                                                                 c.fields.items()))
        return out


def _key(kind: str, item: dict[str, Any]) -> str:
    return f"{item['source']} -> {item['target']}" if kind == "links" else str(item["id"])


def _kind_diff(kind: str, a: list[dict[str, Any]], b: list[dict[str, Any]]) -> KindDiff:
    in_a = {_key(kind, x): x for x in a}
    in_b = {_key(kind, x): x for x in b}
    changed = []
    for k in in_a.keys() & in_b.keys():
        x, y = in_a[k], in_b[k]
        fields = {f: (x.get(f), y.get(f)) for f in sorted(x.keys() | y.keys()) if x.get(f) != y.get(f)}
        if fields:
            changed.append(Changed(k, fields))
    order = {k: i for i, k in enumerate([*in_a, *in_b])}
    return KindDiff(added=tuple(k for k in in_b if k not in in_a), removed=tuple(k for k in in_a if k not in in_b),
                    changed=tuple(sorted(changed, key=lambda c: order[c.id])))


def diff(a: Network, b: Network) -> NetworkDiff:
    """The structural difference from ``a`` to ``b``: objects added, removed and changed, with the fields."""
    da, db = network_to_data(a), network_to_data(b)
    kinds = {kind: _kind_diff(kind, da.get(kind, []), db.get(kind, [])) for kind in KINDS}
    head = {k: (da.get(k), db.get(k)) for k in sorted((da.keys() | db.keys()) - set(KINDS))
            if da.get(k) != db.get(k)}
    return NetworkDiff(**kinds, network=head)
