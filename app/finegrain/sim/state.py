"""What the simulation's states are made of, and the rule each stateful class keeps.

A stateful class (``World``, ``LearningMap``, ``FaultInjector``, ``VehicleEnv``, ``NetworkController``, and the
engine's ``Engine``) has ``state()``, an immutable value of everything a run changes in it (frozen dataclasses,
read-only copies of arrays, tuples, nested states; what is itself immutable and shared, such as a terrain, a
gradient field, settings or a VMT reading, is held as it is), and ``restore(state)``, after which it runs on
exactly as the object the state was taken of. Every attribute of an instance is a field of its state (by name,
without the leading underscore) or declared in the class: ``STATIC`` (given at construction or by the caller,
shared, never changed by a run) or ``DERIVED`` (caches, scratch and index arrays: remade by ``restore`` from the
state and the static parts). ``undeclared`` names an attribute that is neither (tests/sim/test_state.py fails on
it), so a new attribute is either rewound or said not to need it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np


def frozen(a: np.ndarray) -> np.ndarray:
    """A read-only copy of ``a``."""
    out = np.array(a, copy=True)
    out.flags.writeable = False
    return out


def _freeze(d: Mapping) -> Mapping:
    return MappingProxyType({k: _freeze(v) if isinstance(v, Mapping) else v for k, v in d.items()})


def _thaw(d: Mapping) -> dict:
    return {k: _thaw(v) if isinstance(v, Mapping) else v for k, v in d.items()}


@dataclass(frozen=True)
class GeneratorState:
    """A numpy generator as its bit generator's kind and state (read-only)."""

    kind: type
    state: Mapping[str, Any]

    @classmethod
    def of(cls, g: np.random.Generator) -> "GeneratorState":
        return cls(type(g.bit_generator), _freeze(g.bit_generator.state))

    def generator(self) -> np.random.Generator:
        """A new generator in this state: it draws what the one this was taken of draws next."""
        g = np.random.Generator(self.kind(0))  # (seeded: no entropy drawn for a state about to be set)
        g.bit_generator.state = _thaw(self.state)
        return g


def undeclared(obj: Any, state: Any) -> list[str]:
    """The attributes of ``obj`` that are neither a field of ``state`` (by name, without the leading underscore)
    nor declared in ``STATIC`` or ``DERIVED`` of ``obj``'s class."""
    fields = {f.name for f in dataclasses.fields(state)}
    declared = getattr(type(obj), "STATIC", frozenset()) | getattr(type(obj), "DERIVED", frozenset())
    return sorted(a for a in vars(obj) if a.lstrip("_") not in fields and a not in declared)
