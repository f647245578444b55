"""Edits of a running network as typed data: one pydantic model per edit, a union ``Edit`` on ``"op"``.

The REST API and the UI build these and nothing else; ``Runtime.apply`` runs
them. An edit changes the network's plain data (``apply_to``); a batch is then
validated as a whole, so it either yields a valid network or raises
``NetworkError`` (paths into the edited network) and changes nothing.
``EditError`` is for an edit that names something the network does not have
(a 404, not a 422). Every edit says in one line what it does (``describe``),
for the undo history.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, TypeAdapter

from finegrain.build.paper import escape_fragment, pursue_goal_fragment
from finegrain.model import (
    Behavior,
    Group,
    Link,
    Network,
    NetworkError,
    Problem,
    Unit,
    network_to_data,
    validate_network,
)
from finegrain.model.io import upgrade
from finegrain.model.schema import Meta, Number, OutputFunction, Point, Text, UnitId, Weight

Data = dict[str, Any]
_LISTS = ("behaviors", "groups", "units", "links")


class EditError(LookupError):
    """The edit names a unit, link, group or behavior that the network does not have."""

    def __init__(self, message: str, path: str = ""):
        super().__init__(message)
        self.path = path


class Body(BaseModel):
    """Strict like the format: unknown keys, NaN and strings for numbers are errors."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class BaseEdit(Body):
    """One change of the network, as data; each subclass has an ``op`` literal, its tag in the union."""

    if TYPE_CHECKING:  # declared for mypy only: a pydantic field here would precede each subclass's fields
        op: str

    @property
    def op_name(self) -> str:
        """The edit's ``op``."""
        return self.op

    def apply_to(self, data: Data) -> None:
        """Change the network's plain data in place (validated by the caller)."""
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError


def _find(items: list[Data], what: str, **key: str) -> int:
    for i, item in enumerate(items):
        if all(item.get(k) == v for k, v in key.items()):
            return i
    raise EditError(f"no {what} {' -> '.join(key.values())!r}")


def _fields(edit: BaseModel, selectors: set[str]) -> Data:
    """The fields an edit changes (those it was given), as JSON data; None removes a field."""
    return edit.model_dump(mode="json", exclude_unset=True, exclude={"op", *selectors})


def _patch(item: Data, fields: Data) -> Data:
    merged = {**item, **fields}
    return {k: v for k, v in merged.items() if v is not None}


def _changes(fields: Data) -> str:
    return ", ".join(f"{k} {_brief(v)}" if v is not None else f"no {k}" for k, v in fields.items()) or "nothing"


def _brief(value: Any) -> str:
    if isinstance(value, dict) and "fn" in value:
        args = ", ".join(f"{k} {v:g}" if isinstance(v, (int, float)) else f"{k} {v}"
                         for k, v in value.items() if k != "fn")
        return f"{value['fn']}({args})" if args else str(value["fn"])
    if isinstance(value, list) and all(isinstance(v, (int, float)) for v in value):
        return "(" + ", ".join(f"{v:g}" for v in value) + ")"
    return str(value)


# --- units --------------------------------------------------------------------------------------


class AddUnit(BaseEdit):
    """Append a unit."""

    op: Literal["add_unit"] = "add_unit"
    unit: Unit

    def apply_to(self, data: Data) -> None:
        _items(data, "units").append(self.unit.model_dump(mode="json", exclude_unset=True))

    def describe(self) -> str:
        u = self.unit
        return f"add {u.kind} unit {u.id}" + (f" to {u.group}" if u.group else "")


class UnitPatch(Body):
    """A partial unit: the fields to change; a field set to null is removed. A new ``id`` renames the unit
    and its links."""

    id: UnitId | None = None
    kind: Literal["input", "compute"] | None = None
    group: Text | None = None
    activation: Literal["sum", "product", "max", "min", "wta"] | None = None
    output: OutputFunction | None = None
    update_on: Annotated[list[Text], Field(min_length=1, max_length=64)] | None = None
    tag: Text | None = None
    label: Text | None = None
    position: Point | None = None
    meta: Meta | None = None


class PatchUnit(BaseEdit, UnitPatch):
    """Change fields of the unit ``unit``."""

    op: Literal["patch_unit"] = "patch_unit"
    unit: UnitId = Field(description="the id of the unit to change")

    def apply_to(self, data: Data) -> None:
        i = _find(_items(data, "units"), "unit", id=self.unit)
        unit = _items(data, "units")[i] = _patch(_items(data, "units")[i], _fields(self, {"unit"}))
        new_id = unit.get("id")
        if new_id != self.unit and "links" in data:
            data["links"] = [{**link, **{end: new_id for end in ("source", "target") if link[end] == self.unit}}
                             if self.unit in (link["source"], link["target"]) else link for link in data["links"]]

    def describe(self) -> str:
        return f"change unit {self.unit}: {_changes(_fields(self, {'unit'}))}"


class DeleteUnit(BaseEdit):
    """Remove a unit and every link to or from it."""

    op: Literal["delete_unit"] = "delete_unit"
    id: UnitId

    def apply_to(self, data: Data) -> None:
        del _items(data, "units")[_find(_items(data, "units"), "unit", id=self.id)]
        data["links"] = [link for link in _items(data, "links") if self.id not in (link["source"], link["target"])]

    def describe(self) -> str:
        return f"delete unit {self.id} and its links"


# --- links --------------------------------------------------------------------------------------


class AddLink(BaseEdit):
    op: Literal["add_link"] = "add_link"
    link: Link

    def apply_to(self, data: Data) -> None:
        _items(data, "links").append(self.link.model_dump(mode="json", exclude_unset=True))

    def describe(self) -> str:
        return f"add link {self.link.source} -> {self.link.target} ({self.link.weight:+g})"


class LinkPatch(Body):
    """The fields of a link to change: its weight, its meta (null removes it)."""

    weight: Weight | None = None
    meta: Meta | None = None


class PatchLink(BaseEdit, LinkPatch):
    """Change the link ``source -> target``."""

    op: Literal["patch_link"] = "patch_link"
    source: UnitId
    target: UnitId

    def apply_to(self, data: Data) -> None:
        i = _find(_items(data, "links"), "link", source=self.source, target=self.target)
        _items(data, "links")[i] = _patch(_items(data, "links")[i], _fields(self, {"source", "target"}))

    def describe(self) -> str:
        fields = _fields(self, {"source", "target"})
        if set(fields) == {"weight"} and fields["weight"] is not None:
            return f"set link {self.source} -> {self.target} to {fields['weight']:+g}"
        return f"change link {self.source} -> {self.target}: {_changes(fields)}"


class DeleteLink(BaseEdit):
    op: Literal["delete_link"] = "delete_link"
    source: UnitId
    target: UnitId

    def apply_to(self, data: Data) -> None:
        del _items(data, "links")[_find(_items(data, "links"), "link", source=self.source, target=self.target)]

    def describe(self) -> str:
        return f"delete link {self.source} -> {self.target}"


# --- groups and behaviors -------------------------------------------------------------------------


class AddGroup(BaseEdit):
    op: Literal["add_group"] = "add_group"
    group: Group

    def apply_to(self, data: Data) -> None:
        _items(data, "groups").append(self.group.model_dump(mode="json", exclude_unset=True))

    def describe(self) -> str:
        return f"add group {self.group.id}"


class GroupPatch(Body):
    """The fields of a group to change: label, behavior, meta (null removes the field)."""

    label: Text | None = None
    behavior: Text | None = None
    meta: Meta | None = None


class PatchGroup(BaseEdit, GroupPatch):
    op: Literal["patch_group"] = "patch_group"
    group: Text = Field(description="the id of the group to change")

    def apply_to(self, data: Data) -> None:
        i = _find(_items(data, "groups"), "group", id=self.group)
        _items(data, "groups")[i] = _patch(_items(data, "groups")[i], _fields(self, {"group"}))

    def describe(self) -> str:
        return f"change group {self.group}: {_changes(_fields(self, {'group'}))}"


class DeleteGroup(BaseEdit):
    """Remove a group (refused while units still belong to it)."""

    op: Literal["delete_group"] = "delete_group"
    id: Text

    def apply_to(self, data: Data) -> None:
        del _items(data, "groups")[_find(_items(data, "groups"), "group", id=self.id)]

    def describe(self) -> str:
        return f"delete group {self.id}"


class PursueGoalParams(Body):
    """PURSUE GOAL's template parameters; by default the network's own ``meta.headings_deg``."""

    k: Annotated[int, Field(ge=2, le=361)] | None = None
    span_deg: Annotated[Number, Field(gt=0, le=180)] | None = None


class FragmentObjects(Body):
    """Objects to merge into the network (a behavior and what it needs); its links may name existing units."""

    behaviors: list[Behavior] = Field(default_factory=list)
    groups: list[Group] = Field(default_factory=list)
    units: list[Unit] = Field(default_factory=list)
    links: list[Link] = Field(default_factory=list)


TEMPLATES = ("pursue_goal", "escape")  # PURSUE GOAL (level 2), ESCAPE (level 3: needs level 2)


class BehaviorSource(Body):
    """Where a new behavior comes from: a named template (with its params) or a fragment; exactly one."""

    template: Literal["pursue_goal", "escape"] | None = None
    params: PursueGoalParams | None = None
    fragment: FragmentObjects | None = None


class AddBehavior(BaseEdit, BehaviorSource):
    """Add a behavior (a level of competence) from a template or a fragment."""

    op: Literal["add_behavior"] = "add_behavior"

    def objects(self, data: Data) -> Data:
        if (self.template is None) == (self.fragment is None):
            raise NetworkError([Problem("template", "give either a template or a fragment")])
        if self.fragment is not None:
            if self.params is not None:
                raise NetworkError([Problem("params", "params go with a template, not a fragment")])
            return self.fragment.model_dump(mode="json", exclude_unset=True)
        heads = (data.get("meta") or {}).get("headings_deg") or []
        p = self.params or PursueGoalParams()
        k = p.k if p.k is not None else (len(heads) or 15)
        span = p.span_deg if p.span_deg is not None else max((abs(h) for h in heads), default=70)
        make = escape_fragment if self.template == "escape" else pursue_goal_fragment
        return make(k, float(span))

    def apply_to(self, data: Data) -> None:
        for key, items in self.objects(data).items():
            if key in _LISTS:
                _items(data, key).extend(items)

    def describe(self) -> str:
        if self.template is not None:
            return f"add behavior {self.template} (template)"
        names = [b.id for b in self.fragment.behaviors] if self.fragment else []
        return f"add behavior {', '.join(names) or '(objects)'} (fragment)"


class BehaviorPatch(Body):
    """The fields of a behavior to change (null removes one), e.g. ``{"enabled": false}``."""

    level: Annotated[int, Field(ge=1)] | None = None
    label: Text | None = None
    enabled: bool | None = None
    meta: Meta | None = None


class PatchBehavior(BaseEdit, BehaviorPatch):
    op: Literal["patch_behavior"] = "patch_behavior"
    behavior: Text = Field(description="the id of the behavior to change")

    def apply_to(self, data: Data) -> None:
        i = _find(_items(data, "behaviors"), "behavior", id=self.behavior)
        _items(data, "behaviors")[i] = _patch(_items(data, "behaviors")[i], _fields(self, {"behavior"}))

    def describe(self) -> str:
        return f"change behavior {self.behavior}: {_changes(_fields(self, {'behavior'}))}"


class SetEnabled(BaseEdit):
    """Switch a behavior (a level of competence) on or off."""

    op: Literal["set_enabled"] = "set_enabled"
    behavior: Text
    enabled: bool

    def apply_to(self, data: Data) -> None:
        i = _find(_items(data, "behaviors"), "behavior", id=self.behavior)
        _items(data, "behaviors")[i] = {**_items(data, "behaviors")[i], "enabled": self.enabled}

    def describe(self) -> str:
        return f"{'enable' if self.enabled else 'disable'} behavior {self.behavior}"


class DeleteBehavior(BaseEdit):
    """Remove a behavior (refused while groups still belong to it)."""

    op: Literal["delete_behavior"] = "delete_behavior"
    id: Text

    def apply_to(self, data: Data) -> None:
        del _items(data, "behaviors")[_find(_items(data, "behaviors"), "behavior", id=self.id)]

    def describe(self) -> str:
        return f"delete behavior {self.id}"


# --- the whole network --------------------------------------------------------------------------


class ReplaceNetwork(BaseEdit):
    """Run another network (an import); older format versions are upgraded first."""

    op: Literal["replace_network"] = "replace_network"
    network: Annotated[Network, BeforeValidator(lambda v: upgrade(v) if isinstance(v, dict) else v)]

    def apply_to(self, data: Data) -> None:
        data.clear()
        data.update(_data_of(self.network))

    def describe(self) -> str:
        n = self.network
        return f"replace the network ({n.name or 'unnamed'}, {len(n.units)} units, {len(n.links)} links)"


Edit = Annotated[
    Union[AddUnit, PatchUnit, DeleteUnit, AddLink, PatchLink, DeleteLink, AddGroup, PatchGroup, DeleteGroup,
          AddBehavior, PatchBehavior, SetEnabled, DeleteBehavior, ReplaceNetwork],
    Field(discriminator="op"),
]
EDIT_ADAPTER: TypeAdapter[Any] = TypeAdapter(Edit)
EDIT_TYPES: tuple[type[BaseEdit], ...] = (
    AddUnit, PatchUnit, DeleteUnit, AddLink, PatchLink, DeleteLink, AddGroup, PatchGroup, DeleteGroup,
    AddBehavior, PatchBehavior, SetEnabled, DeleteBehavior, ReplaceNetwork)
EDIT_OPS = frozenset(m.model_fields["op"].default for m in EDIT_TYPES)


class EditBatch(BaseModel):
    """Edits applied atomically: all or none, as one revision and one entry of the undo history."""

    model_config = ConfigDict(extra="forbid", strict=True)
    edits: Annotated[list[Edit], Field(min_length=1, max_length=10_000)]


def _data_of(net: Network) -> Data:
    return network_to_data(net)


def _copy(data: Data) -> Data:
    return {k: list(v) if isinstance(v, list) else v for k, v in data.items()}


def _items(data: Data, key: str) -> list[Data]:
    """One of the network's lists, created when the network has none (so unchanged networks dump as they were)."""
    return data.setdefault(key, [])


def describe(batch: Sequence[BaseEdit]) -> str:
    text = "; ".join(e.describe() for e in batch[:3])
    return text + (f"; and {len(batch) - 3} more" if len(batch) > 3 else "")


def _at(k: int, batch: Sequence[BaseEdit], exc: EditError | NetworkError) -> Exception:
    """The error of the ``k``-th edit of a batch, its paths prefixed with ``edits[k]``."""
    if len(batch) == 1:
        return exc
    if isinstance(exc, EditError):
        return EditError(str(exc), path=f"edits[{k}]")
    return NetworkError([Problem(f"edits[{k}]: {p.path}" if p.path else f"edits[{k}]", p.message)
                         for p in exc.problems])


def apply_edits(net: Network, batch: Sequence[BaseEdit], data: Data | None = None) -> tuple[Network, Data]:
    """The network after ``batch`` (validated once, as a whole), and its plain data.

    ``data``: the network's plain data if the caller has it (it is not changed: edits replace the objects they
    change, in copies of the lists). Raises ``EditError`` or ``NetworkError`` naming the edit at fault; ``net``
    is untouched."""
    if len(batch) == 1 and isinstance(batch[0], ReplaceNetwork):
        # An import: its network was validated when it was made, and is the whole result.
        return batch[0].network, _data_of(batch[0].network)
    data = _copy(data if data is not None else _data_of(net))
    for k, edit in enumerate(batch):
        try:
            edit.apply_to(data)
        except (EditError, NetworkError) as exc:
            raise _at(k, batch, exc) from None
    try:
        return validate_network(data), data
    except NetworkError as exc:
        if len(batch) == 1:
            raise
        first_bad = _first_invalid(net, batch)
        raise _at(first_bad, batch, exc) from None


def _first_invalid(net: Network, batch: Sequence[BaseEdit]) -> int:
    """The first edit after which the network is no longer valid (only looked for when a batch fails)."""
    data = _data_of(net)
    for k, edit in enumerate(batch):
        edit.apply_to(data)
        try:
            validate_network(data)
        except NetworkError:
            return k
    return len(batch) - 1
