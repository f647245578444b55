"""Why the vehicle chose what it chose: the votes into TURN CHOICES by behavior, and what drove SPEED.

``explain(state)`` reads a state, not the runtime: anything with the fields
of ``DecisionState`` (a ``Snapshot`` now, a recorded tick later). The votes
are the contributions ``O_i * W_ij`` that produced each unit's activation,
read at the network step at which the unit last updated (a gated unit holds
between its tags), so that for a ``sum`` unit they add up to its activation
before clipping. A unit's behavior is its group's.

Also here: how a unit's functions and its update state read to a person
(``function_text``, ``update_state``), shared by the inspector.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from finegrain.model import Network, link_ends

NO_BEHAVIOR = "(no behavior)"
_CHAIN_DEPTH = 12


class DecisionState(Protocol):
    """What ``explain`` reads (a ``Snapshot`` has all of it); read-only, so frozen dataclasses satisfy it."""

    @property
    def tick(self) -> int: ...
    @property
    def step(self) -> int: ...
    @property
    def arbitration(self) -> str: ...
    @property
    def network(self) -> Network: ...
    @property
    def unit_ids(self) -> tuple[str, ...]: ...
    @property
    def activations(self) -> np.ndarray: ...
    @property
    def outputs(self) -> np.ndarray: ...
    @property
    def updated_at(self) -> np.ndarray: ...  # per unit: engine step of its last update (-1: not since the engine began)
    @property
    def updated_tick(self) -> np.ndarray: ...  # per unit: the control tick of that step (-1: not known)
    @property
    def last_contributions(self) -> np.ndarray: ...  # per link in file order: O_i * W_ij at its target's last update
    @property
    def clamps(self) -> dict[str, float]: ...


@dataclass(frozen=True, eq=False)
class Decision:
    """A ``DecisionState`` held by value: the state after a tick (or a network step inside it), as a recording
    re-derives it or a comparison reads it off a controller."""

    tick: int
    step: int
    arbitration: str
    network: Network
    unit_ids: tuple[str, ...]
    activations: np.ndarray
    outputs: np.ndarray
    updated_at: np.ndarray
    updated_tick: np.ndarray
    last_contributions: np.ndarray
    clamps: dict[str, float]


@dataclass(frozen=True)
class _Structure:
    """What the explanation needs of a network, computed once per network object."""

    index: dict[str, int]
    behavior_of: tuple[str, ...]  # per unit
    incoming: tuple[tuple[int, ...], ...]  # per unit: its links, in file order


_CACHE: dict[int, tuple[Network, _Structure]] = {}


def _structure(net: Network) -> _Structure:
    hit = _CACHE.get(id(net))
    if hit is not None and hit[0] is net:
        return hit[1]
    groups = {g.id: g.behavior for g in net.groups}
    index = net.unit_index()
    incoming: list[list[int]] = [[] for _ in net.units]
    for k, target in enumerate(link_ends(net).target.tolist()):
        incoming[target].append(k)
    behavior_of = tuple((groups.get(u.group) if u.group is not None else None) or NO_BEHAVIOR for u in net.units)
    s = _Structure(index, behavior_of, tuple(tuple(x) for x in incoming))
    if len(_CACHE) > 8:
        _CACHE.clear()
    _CACHE[id(net)] = (net, s)
    return s


def votes_of(state: DecisionState, uid: str) -> dict[str, float]:
    """The contributions into ``uid`` at its last update, summed by the behavior of their source units."""
    net, s = state.network, _structure(state.network)
    out: dict[str, float] = {}
    for k in s.incoming[s.index[uid]]:
        b = s.behavior_of[s.index[net.links[k].source]]
        out[b] = out.get(b, 0.0) + float(state.last_contributions[k])
    return out


def contributions_of(state: DecisionState, uid: str) -> list[dict[str, Any]]:
    """Each incoming link of ``uid``: source, its behavior, weight, and ``O_i * W_ij`` at the last update and now."""
    net, s = state.network, _structure(state.network)
    o = np.asarray(state.outputs)
    rows = []
    for k in s.incoming[s.index[uid]]:
        link = net.links[k]
        i = s.index[link.source]
        rows.append({"source": link.source, "behavior": s.behavior_of[i], "weight": link.weight,
                     "at_update": float(state.last_contributions[k]), "now": float(o[i] * link.weight)})
    return rows


def _pick(scores: np.ndarray) -> int:
    """The ``wta``'s choice over clipped scores: the highest, ties to the lowest index."""
    return int(np.argmax(np.clip(scores, -1.0, 1.0)))


def explain(state: DecisionState) -> dict[str, Any]:
    """The turn decision (per heading: votes by behavior, total, winner; runner-up, margin; the heading
    that would win without each behavior's votes) and the speed decision of ``state``."""
    net = state.network
    meta = net.meta or {}
    arb = meta.get("arbitration") or {}
    group = arb.get("fusion_group") or "turn_choices"
    choice = arb.get("choice_group") or "chosen_turn"
    s = _structure(net)
    fusion = [u.id for u in net.group_units(group)]
    chosen = [u.id for u in net.group_units(choice)]
    heads_deg = meta.get("headings_deg")
    heads: list[Any] = heads_deg if isinstance(heads_deg, list) else []
    a = np.asarray(state.activations)
    behaviors = sorted({b for uid in fusion for b in votes_of(state, uid)},
                       key=lambda b: (b == NO_BEHAVIOR, b))
    votes = np.array([[votes_of(state, uid).get(b, 0.0) for b in behaviors] for uid in fusion]).reshape(
        len(fusion), len(behaviors))
    totals = votes.sum(axis=1)
    winner = next((k for k, uid in enumerate(chosen) if a[s.index[uid]] == 1.0), None)
    if winner is not None and winner >= len(fusion):
        winner = None

    def heading(k: int | None) -> float | None:
        return float(heads[k]) if k is not None and k < len(heads) else None

    rows = []
    for k, uid in enumerate(fusion):
        i = s.index[uid]
        rows.append({"unit": uid, "heading_deg": heading(k),
                     "votes": {b: float(v) for b, v in zip(behaviors, votes[k], strict=True)},
                     "total": float(totals[k]), "activation": float(a[i]), "winner": k == winner,
                     "updated_step": int(state.updated_at[i]), "updated_tick": int(state.updated_tick[i]),
                     "clamped": uid in state.clamps})
    runner = None
    if winner is not None and len(fusion) > 1:
        rest = np.where(np.arange(len(fusion)) == winner, -np.inf, totals)
        runner = int(np.argmax(rest))
    out: dict[str, Any] = {
        "tick": state.tick, "step": state.step, "arbitration": state.arbitration, "group": group,
        "choice_group": choice, "behaviors": behaviors, "headings": rows,
        "winner": None if winner is None else {"unit": fusion[winner], "heading_deg": heading(winner),
                                               "total": float(totals[winner])},
        "runner_up": None if runner is None else {"unit": fusion[runner], "heading_deg": heading(runner),
                                                  "total": float(totals[runner])},
        "margin": None if runner is None else float(totals[winner] - totals[runner]),
        "without": {b: heading(_pick(totals - votes[:, j])) for j, b in enumerate(behaviors)} if fusion else {},
        "speed": explain_unit(state, "speed") if "speed" in s.index else None,
    }
    if state.arbitration != "fusion":
        out["note"] = (f"{state.arbitration} arbitration: the votes are each behavior's preferences; the fusion "
                       f"group's activations are the commanding behavior's choice, not their sum")
    return out


def explain_unit(state: DecisionState, uid: str) -> dict[str, Any]:
    """What drove ``uid``: its votes by behavior at its last update, and the chain upstream along the
    contribution that decided each unit (a sum's largest, a ``min``'s smallest, a ``max``'s largest, a
    ``product``'s smallest factor). ``total`` is what its activation function made of them (before clipping)."""
    net, s = state.network, _structure(state.network)
    a, o = np.asarray(state.activations), np.asarray(state.outputs)
    chain: list[dict[str, Any]] = []
    seen: set[str] = set()
    at: str | None = uid
    while at is not None and at not in seen and len(chain) < _CHAIN_DEPTH:
        seen.add(at)
        i = s.index[at]
        u = net.units[i]
        rows = contributions_of(state, at)
        chain.append({"unit": at, "behavior": s.behavior_of[i], "activation": float(a[i]), "output": float(o[i]),
                      "votes": votes_of(state, at), "updated_step": int(state.updated_at[i]),
                      "updated_tick": int(state.updated_tick[i])})
        if u.is_input or not rows:
            break
        fn = u.activation_fn
        if fn == "min":
            best = min(rows, key=lambda r: r["at_update"])
        elif fn == "max":
            best = max(rows, key=lambda r: r["at_update"])
        else:
            best = (min if fn == "product" else max)(rows, key=lambda r: abs(r["at_update"]))
        chain[-1]["driven_by"] = best["source"]
        if at == uid:
            values = [r["at_update"] for r in rows]
            total = {"min": min, "max": max}.get(fn, sum)(values) if fn != "product" else float(np.prod(values))
        at = best["source"]
    head = chain[0]
    if "driven_by" not in head:  # an input, or no link: its votes are its sum
        total = sum(head["votes"].values())
    return {"unit": uid, "activation": head["activation"], "output": head["output"], "votes": head["votes"],
            "total": float(total), "chain": chain}


# --- how a unit reads to a person (the inspector) ---------------------------------------------------------


def _num(x: float) -> str:
    return f"{x:g}"


def function_text(unit) -> str:
    """A unit's output function as a person writes it: ``linear(gain 1.5, bias 0)``, ``piecewise((-1, 0) ...)``."""
    f = unit.output_fn
    if f.fn in ("identity", "relu"):
        return f.fn
    if f.fn == "piecewise":
        return "piecewise(" + " ".join(f"({_num(x)}, {_num(y)})" for x, y in f.points) + ")"
    params = {"linear": ("gain", "bias"), "threshold": ("theta", "high", "low"), "tanh": ("gain",)}[f.fn]
    return f"{f.fn}(" + ", ".join(f"{p} {_num(getattr(f, p))}" for p in params) + ")"


def update_state(state: DecisionState, uid: str) -> str:
    """Whether ``uid`` updated in the last step or holds, since which step and tick, and what it waits for."""
    s = _structure(state.network)
    i = s.index[uid]
    u = state.network.units[i]
    if uid in state.clamps:
        return f"clamped at {state.clamps[uid]:+.3f}"
    if u.is_input:
        return "input: set by its stream"
    step, tick = int(state.updated_at[i]), int(state.updated_tick[i])
    when = "not since the engine began (a reset or a recompile)" if step < 0 else \
        f"step {step}" + (f", tick {tick}" if tick >= 0 else "")
    if u.update_on is None:
        return f"updates every step (last: {when})"
    if tick == state.tick:
        return f"updated this tick, at {when}; it updates on {' or '.join(u.update_on)}"
    return f"holding since {when}; waiting for {' or '.join(u.update_on)}"
