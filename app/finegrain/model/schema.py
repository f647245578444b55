"""Format v1 of a behavior network as strict pydantic data.

The models check types and shapes; the rules that relate objects to one
another (ids, links, tags, groups, ``wta``) live in ``rules.py`` and run as
the network's own validator, so a ``Network`` that exists is a valid one.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Union

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ModelWrapValidatorHandler,
    PlainValidator,
    SerializationInfo,
    SerializerFunctionWrapHandler,
    ValidationInfo,
    WithJsonSchema,
    WrapSerializer,
    model_validator,
)
from pydantic_core import PydanticCustomError

FORMAT = "finegrain.network"
VERSION = 1

UNIT_ID_PATTERN = r"^[A-Za-z0-9_.:\-\[\]]{1,128}$"

# Limits of this implementation (not of the format): far above any behavior network, low enough that a
# file or a request body cannot make the server build millions of objects it will refuse anyway.
MAX_TEXT = 256  # a label, a group or behavior id, a tag
MAX_DESCRIPTION = 10_000
MAX_UNITS = 200_000
MAX_LINKS = 2_000_000
MAX_GROUPS = 20_000  # also behaviors
MAX_UPDATE_ON = 64
MAX_POINTS = 256  # of a piecewise output function


def _finite_number(value: Any) -> int | float:
    # Booleans are ints in Python and strings coerce in lax mode: refuse both.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise PydanticCustomError("finite_number", "expected a finite number")
    if isinstance(value, float) and not math.isfinite(value):
        raise PydanticCustomError("finite_number", "expected a finite number, not NaN or infinity")
    return value


def _format_version(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise PydanticCustomError("version", "expected the integer 1")
    if value > VERSION:
        raise PydanticCustomError(
            "version_newer",
            "version {version} is newer than this finegrain reads (it reads version 1)",
            {"version": value},
        )
    if value != VERSION:
        raise PydanticCustomError("version", "unknown format version {version}", {"version": value})
    return value


# Kept as given (an int stays an int) so that load then dump returns the same JSON.
Number = Annotated[Union[int, float], PlainValidator(_finite_number), WithJsonSchema({"type": "number"})]
Weight = Annotated[Number, Field(ge=-1, le=1)]
Text = Annotated[str, Field(min_length=1, max_length=MAX_TEXT)]
UnitId = Annotated[str, Field(pattern=UNIT_ID_PATTERN)]
Meta = dict[str, Any]
Point = Annotated[list[Number], Field(min_length=2, max_length=2)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


# --- output functions: each maps the clipped activation A to an output ----------


class Identity(_Strict):
    """``A``."""

    fn: Literal["identity"]


class Linear(_Strict):
    """``gain*A + bias``."""

    fn: Literal["linear"]
    gain: Number = 1
    bias: Number = 0


class Threshold(_Strict):
    """``high`` if ``A >= theta`` else ``low``."""

    fn: Literal["threshold"]
    theta: Number = 0
    high: Number = 1
    low: Number = 0


class Tanh(_Strict):
    """``tanh(gain*A)``."""

    fn: Literal["tanh"]
    gain: Number = 1


class Relu(_Strict):
    """``max(0, A)``."""

    fn: Literal["relu"]


class Piecewise(_Strict):
    """Linear interpolation through ``points``, constant beyond the first and last."""

    fn: Literal["piecewise"]
    points: Annotated[list[Point], Field(min_length=2, max_length=MAX_POINTS)]


OutputFunction = Annotated[
    Union[Identity, Linear, Threshold, Tanh, Relu, Piecewise], Field(discriminator="fn")
]
OUTPUT_FUNCTIONS = ("identity", "linear", "threshold", "tanh", "relu", "piecewise")
Activation = Literal["sum", "product", "max", "min", "wta"]
ACTIVATIONS: tuple[Activation, ...] = ("sum", "product", "max", "min", "wta")


# --- the network's objects ----------------------------------------------------------


class Behavior(_Strict):
    """A behavior: a level of competence's named set of groups, switchable as a whole."""

    id: Text
    level: Annotated[int, Field(ge=1)]
    label: Text | None = None
    enabled: bool = True
    meta: Meta | None = None


class Group(_Strict):
    """A place-coded group of units; its index order is the order of its units in ``units``."""

    id: Text
    label: Text | None = None
    behavior: Text | None = None
    meta: Meta | None = None


class Unit(_Strict):
    """One unit: an input set from outside, or a compute unit with an activation and output."""

    id: UnitId
    kind: Literal["input", "compute"] = "compute"
    group: Text | None = None
    activation: Activation | None = None
    output: OutputFunction | None = None
    update_on: Annotated[list[Text], Field(min_length=1, max_length=MAX_UPDATE_ON)] | None = None
    tag: Text | None = None
    label: Text | None = None
    position: Point | None = None
    meta: Meta | None = None

    @property
    def is_input(self) -> bool:
        return self.kind == "input"

    @property
    def activation_fn(self) -> str:
        return self.activation or "sum"

    @property
    def output_fn(self) -> Identity | Linear | Threshold | Tanh | Relu | Piecewise:
        return self.output or Identity(fn="identity")

    @property
    def emitted_tag(self) -> str:
        """The tag an input unit emits: its own ``tag``, else its group's id, else its id."""
        return self.tag or self.group or self.id


class Link(_Strict):
    """A weighted link; it carries ``O_source * weight`` to its target every step."""

    source: UnitId
    target: UnitId
    weight: Weight
    meta: Meta | None = None


def _links_as_list(value: Any) -> Any:
    """A ``LinkList`` (links.py) given where links are validated: as the list of its links."""
    from .links import LinkList

    return list(value) if isinstance(value, LinkList) else value


def _dump_links(value: Any, handler: SerializerFunctionWrapHandler, info: SerializationInfo) -> Any:
    """A network's links as pydantic dumps a list of ``Link``; a ``LinkList`` from its arrays."""
    from .links import LinkList

    if not isinstance(value, LinkList):
        return handler(value)
    if info.include is not None or info.exclude is not None:
        return handler(list(value))
    return value.dump(info.mode, info.exclude_unset, info.exclude_none, info.exclude_defaults)


# A network's links: a list of ``Link``, or (read by the fast path) a ``LinkList`` that makes them when read.
Links = Annotated[list[Link], BeforeValidator(_links_as_list), WrapSerializer(_dump_links)]

Version = Annotated[int, PlainValidator(_format_version), WithJsonSchema({"const": 1, "type": "integer"})]


class _Document(_Strict):
    """The fields that a network file and a fragment file share, in file order."""

    format: str
    version: Version
    name: Text | None = None
    description: Annotated[str, Field(max_length=MAX_DESCRIPTION)] | None = None
    behaviors: list[Behavior] = Field(default_factory=list, max_length=MAX_GROUPS)
    groups: list[Group] = Field(default_factory=list, max_length=MAX_GROUPS)
    units: list[Unit] = Field(default_factory=list, max_length=MAX_UNITS)
    links: list[Link] = Field(default_factory=list, max_length=MAX_LINKS)
    meta: Meta | None = None


class Network(_Document):
    """A whole behavior network, format version 1. Constructing one validates every rule."""

    format: Literal["finegrain.network"]
    units: list[Unit] = Field(max_length=MAX_UNITS)
    links: Links = Field(max_length=MAX_LINKS)

    @model_validator(mode="wrap")
    @classmethod
    def _check_rules(cls, data: Any, handler: ModelWrapValidatorHandler["Network"],
                     info: ValidationInfo) -> "Network":
        from .rules import NetworkRuleViolation, rule_violations

        if isinstance(data, Network):
            # Made by validation, so valid: a field of type Network (an import's edit) given one takes it as it
            # is (an "after" validator would check a million links again).
            return data
        net = handler(data)
        # The fast load (fastload.py) checks the rules between links itself, on arrays.
        links = not (isinstance(info.context, dict) and info.context.get("link_rules") is False)
        problems = rule_violations(net, links=links)
        if problems:
            raise NetworkRuleViolation(problems)
        return net

    def unit_index(self) -> dict[str, int]:
        return {u.id: i for i, u in enumerate(self.units)}

    def group_units(self, group_id: str) -> list[Unit]:
        """The units of a group in index order."""
        return [u for u in self.units if u.group == group_id]

    def input_tags(self) -> set[str]:
        return {u.emitted_tag for u in self.units if u.is_input}


class Fragment(_Document):
    """Objects to merge into a network (a behavior and what it needs), format version 1.

    Its links may name units of the network it is merged into, so a fragment
    is checked as a whole only once merged (``merge_fragment``).
    """

    format: Literal["finegrain.fragment"]
