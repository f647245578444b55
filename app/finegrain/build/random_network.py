"""Seeded random networks for benchmarks and stress tests.

Shaped like the paper's networks, only bigger: place-coded input groups that
emit one of ``n_tags`` sensor tags (every ``input_every``-th group), compute
groups of every activation (``wta`` groups too) and output function, a share
of gated units, behaviors at several levels (one of them disabled), ``depth``
layers of compute groups, and local links: a unit reads mostly from the layer
below, from about ``window`` groups near its own place, and a few lateral
links inside a group make cycles. As in a behavior network, a group reads
from a few groups near it, not from the whole network.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from finegrain.model import Network, validate_network

_ACTIVATIONS = ("sum", "product", "max", "min", "wta")
_ACTIVATION_SHARE = (0.6, 0.1, 0.1, 0.1, 0.1)


def _output(rng: np.random.Generator) -> dict[str, Any]:
    # Mostly the cheap functions, as in the paper's networks; every function present.
    fn = rng.choice(["identity", "linear", "threshold", "tanh", "relu", "piecewise"],
                    p=[0.35, 0.2, 0.07, 0.07, 0.25, 0.06])
    if fn == "linear":
        return {"fn": "linear", "gain": round(float(rng.uniform(0.5, 2)), 3),
                "bias": round(float(rng.uniform(-0.2, 0.2)), 3)}
    if fn == "threshold":
        return {"fn": "threshold", "theta": round(float(rng.uniform(-0.5, 0.5)), 3)}
    if fn == "tanh":
        return {"fn": "tanh", "gain": round(float(rng.uniform(0.5, 3)), 3)}
    if fn == "piecewise":
        return {"fn": "piecewise", "points": [[-1, -1], [-0.2, 0], [0.2, 0], [1, 1]]}
    return {"fn": str(fn)}


def _groups_and_units(rng: np.random.Generator, n_groups: int, group_size: int, tag_of: dict[int, str],
                      behaviors: list[dict[str, Any]], gated_share: float) -> tuple[list[dict], list[dict]]:
    """The groups and their units: input groups (``tag_of``: each one's tag) and compute groups of every
    activation, each in a random behavior."""
    input_tags = sorted(set(tag_of.values()))
    groups: list[dict] = []
    units: list[dict] = []
    for g in range(n_groups):
        is_input = g in tag_of
        gid = f"in{g}" if is_input else f"g{g}"
        group: dict[str, Any] = {"id": gid}
        if not is_input:
            group["behavior"] = behaviors[int(rng.integers(len(behaviors)))]["id"]
        groups.append(group)
        # The first compute groups take each activation once, so every kind is present.
        n_compute_groups = g - sum(1 for k in tag_of if k < g)
        activation = (_ACTIVATIONS[n_compute_groups] if n_compute_groups < len(_ACTIVATIONS)
                      else str(rng.choice(_ACTIVATIONS, p=_ACTIVATION_SHARE)))
        group_gate = None
        if activation == "wta" and rng.random() < gated_share:
            group_gate = sorted(rng.choice(input_tags, size=min(2, len(input_tags)), replace=False).tolist())
        for k in range(group_size):
            uid = f"{gid}.{k}"
            if is_input:
                units.append({"id": uid, "group": gid, "kind": "input", "tag": tag_of[g]})
                continue
            unit: dict[str, Any] = {"id": uid, "group": gid, "activation": activation, "output": _output(rng)}
            if activation == "wta":
                if group_gate:
                    unit["update_on"] = group_gate
            elif rng.random() < gated_share:
                unit["update_on"] = [str(rng.choice(input_tags))]
            units.append(unit)
    return groups, units


def random_network_data(n_units: int, n_links: int, seed: int = 0, group_size: int = 15, input_every: int = 20,
                        window: int = 20, depth: int = 8, n_tags: int = 16, gated_share: float = 0.2,
                        back_share: float = 0.02) -> dict[str, Any]:
    """Format-v1 data of a random network with about ``n_units`` units and ``n_links`` links."""
    rng = np.random.default_rng(seed)
    n_groups = max(2, -(-n_units // group_size))
    input_groups = set(range(0, n_groups, input_every))
    behaviors = [{"id": f"b{k}", "level": k + 1} for k in range(3)] + [{"id": "off", "level": 1, "enabled": False}]
    # Input groups share a few sensor tags, as a vehicle has a few kinds of sensor.
    tag_of = {g: f"sense{k % n_tags}" for k, g in enumerate(sorted(input_groups))}
    groups, units = _groups_and_units(rng, n_groups, group_size, tag_of, behaviors, gated_share)
    n = len(units)
    # Layers as in the paper's figures: inputs, then compute groups in `depth` layers; a unit
    # reads mostly from the layer below, near its own place in it, so tags die out in about
    # `depth` steps after an input is set.
    group_of = np.repeat(np.arange(n_groups), group_size)
    input_unit = np.isin(group_of, sorted(input_groups))
    compute_groups = [g for g in range(n_groups) if g not in input_groups]
    layer_of_group = np.zeros(n_groups, dtype=np.int64)
    layer_of_group[compute_groups] = 1 + np.arange(len(compute_groups)) * depth // max(1, len(compute_groups))
    layer = layer_of_group[group_of]
    members = [np.flatnonzero(layer == k) for k in range(depth + 1)]
    place = np.zeros(n)
    for m in members:
        place[m] = np.arange(m.size) / max(1, m.size)
    is_wta = np.array([u.get("activation") == "wta" for u in units])
    compute = np.flatnonzero(~input_unit)
    pairs = np.zeros(0, dtype=np.int64)
    for _ in range(8):  # draw until there are enough distinct (source, target) pairs
        tgt = compute[rng.integers(0, compute.size, size=n_links)]
        below = np.where(rng.random(tgt.size) < 0.75, layer[tgt] - 1,
                         (rng.random(tgt.size) * layer[tgt]).astype(np.int64))
        src = np.empty_like(tgt)
        for k in range(depth):  # per source layer: pick a unit near the target's place
            sel = below == k
            size = members[k].size
            half = window * group_size // 2
            at = place[tgt[sel]] * size + rng.integers(-half, half + 1, size=sel.sum())
            src[sel] = members[k][np.clip(at.astype(np.int64), 0, size - 1)]
        # A few lateral links inside a (non-wta) group, in either direction: cycles.
        back = (rng.random(tgt.size) < back_share) & ~is_wta[tgt]
        start = group_of[tgt[back]] * group_size
        src[back] = start + rng.integers(0, group_size, size=back.sum())
        pairs = np.unique(np.r_[pairs, src * n + tgt])
        if pairs.size >= n_links:
            break
    rng.shuffle(pairs)
    pairs = pairs[:n_links]
    weights = np.round(rng.uniform(-1, 1, size=pairs.size), 3)
    ids = [u["id"] for u in units]
    links = [{"source": ids[s], "target": ids[t], "weight": float(w)}
             for s, t, w in zip((pairs // n).tolist(), (pairs % n).tolist(), weights.tolist(), strict=True)]
    return {"format": "finegrain.network", "version": 1, "name": f"random-{n}-{len(links)}-seed{seed}",
            "behaviors": behaviors, "groups": groups, "units": units, "links": links}


def random_network(n_units: int, n_links: int, seed: int = 0, **kw: Any) -> Network:
    return validate_network(random_network_data(n_units, n_links, seed, **kw))
