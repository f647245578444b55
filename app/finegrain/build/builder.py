"""A small Python API for building networks in code.

It writes plain format-v1 data (only the fields you give) and validates the
whole network once, in ``build()``, with the same rules as a file. Unit ids
of a place-coded group are ``<group>.<k>``, k = 0 .. N-1 in index order.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

from finegrain.model import Network, validate_network

Side = Literal["left", "right"]
# Headings increase with the index and positive is to the left, so unit k's left neighbor is k + 1.
_NEIGHBOR_OFFSET = {"left": 1, "right": -1}


def _fields(**kw: Any) -> dict[str, Any]:
    return {k: v for k, v in kw.items() if v is not None}


class NetworkBuilder:
    """Collects behaviors, groups, units and links; ``build()`` returns a validated ``Network``."""

    def __init__(self, name: str | None = None, description: str | None = None, meta: dict | None = None):
        self._head = _fields(name=name, description=description)
        self.meta = meta
        self.behaviors: list[dict[str, Any]] = []
        self.groups: list[dict[str, Any]] = []
        self.units: list[dict[str, Any]] = []
        self.links: list[dict[str, Any]] = []

    # --- objects ------------------------------------------------------------------------

    def behavior(self, id: str, level: int, *, label: str | None = None, enabled: bool | None = None,
                 meta: dict | None = None) -> str:
        self.behaviors.append(_fields(id=id, label=label, level=level, enabled=enabled, meta=meta))
        return id

    def group(self, id: str, *, label: str | None = None, behavior: str | None = None, meta: dict | None = None) -> str:
        self.groups.append(_fields(id=id, label=label, behavior=behavior, meta=meta))
        return id

    def unit(self, id: str, *, group: str | None = None, activation: str | None = None,
             output: dict[str, Any] | None = None, update_on: Sequence[str] | None = None,
             label: str | None = None, position: Sequence[float] | None = None, meta: dict | None = None) -> str:
        """A compute unit (``activation`` defaults to sum, ``output`` to identity)."""
        self.units.append(_fields(
            id=id, group=group, kind="compute", activation=activation, output=output,
            update_on=list(update_on) if update_on is not None else None, label=label,
            position=list(position) if position is not None else None, meta=meta,
        ))
        return id

    def input(self, id: str, *, group: str | None = None, tag: str | None = None, label: str | None = None,
              position: Sequence[float] | None = None, meta: dict | None = None) -> str:
        """An input unit; it emits ``tag``, else its group's id, else its own id."""
        self.units.append(_fields(id=id, group=group, kind="input", tag=tag, label=label,
                                  position=list(position) if position is not None else None, meta=meta))
        return id

    def place_coded(self, group: str, n: int, *, kind: Literal["input", "compute"] = "compute",
                    group_label: str | None = None, behavior: str | None = None,
                    labels: Sequence[str] | None = None, positions: Sequence[Sequence[float]] | None = None,
                    unit_meta: Sequence[dict] | None = None, **unit_fields: Any) -> list[str]:
        """A group of ``n`` units ``<group>.0 .. <group>.<n-1>``, one per choice, all alike."""
        self.group(group, label=group_label, behavior=behavior)
        make = self.input if kind == "input" else self.unit
        return [
            make(f"{group}.{k}", group=group,
                 label=labels[k] if labels is not None else None,
                 position=positions[k] if positions is not None else None,
                 meta=unit_meta[k] if unit_meta is not None else None, **unit_fields)
            for k in range(n)
        ]

    def single(self, group: str, *, kind: Literal["input", "compute"] = "compute", group_label: str | None = None,
               behavior: str | None = None, **unit_fields: Any) -> str:
        """A one-unit group whose unit has the group's id."""
        self.group(group, label=group_label, behavior=behavior)
        make = self.input if kind == "input" else self.unit
        return make(group, group=group, **unit_fields)

    # --- links --------------------------------------------------------------------------

    def link(self, source: str, target: str, weight: float, *, meta: dict | None = None) -> None:
        self.links.append(_fields(source=source, target=target, weight=weight, meta=meta))

    def one_to_one(self, sources: Sequence[str], targets: Sequence[str], weight: float) -> None:
        """Unit k of ``sources`` to unit k of ``targets``; the groups must have the same size."""
        if len(sources) != len(targets):
            raise ValueError(f"one_to_one needs groups of one size, got {len(sources)} and {len(targets)}")
        for s, t in zip(sources, targets, strict=True):
            self.link(s, t, weight)

    def from_neighbor(self, sources: Sequence[str], targets: Sequence[str], side: Side, weight: float) -> None:
        """Each target unit k reads the source unit on its ``side`` (left: k + 1, right: k - 1).

        Units at the edge of the group, which have no neighbor on that side, get no link.
        """
        if len(sources) != len(targets):
            raise ValueError(f"from_neighbor needs groups of one size, got {len(sources)} and {len(targets)}")
        off = _NEIGHBOR_OFFSET[side]
        for k, t in enumerate(targets):
            if 0 <= k + off < len(sources):
                self.link(sources[k + off], t, weight)

    def all_to_one(self, sources: Sequence[str], target: str, weight: float) -> None:
        for s in sources:
            self.link(s, target, weight)

    def one_to_all(self, source: str, targets: Sequence[str], weight: float) -> None:
        for t in targets:
            self.link(source, t, weight)

    # --- result -------------------------------------------------------------------------

    def data(self) -> dict[str, Any]:
        """The network as format-v1 data, not yet validated."""
        out: dict[str, Any] = {"format": "finegrain.network", "version": 1, **self._head}
        out.update(behaviors=self.behaviors, groups=self.groups, units=self.units, links=self.links)
        if self.meta is not None:
            out["meta"] = self.meta
        return out

    def build(self) -> Network:
        """Validate and return the network; raises ``NetworkError`` naming every problem."""
        return validate_network(self.data())
