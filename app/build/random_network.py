"""Seeded random networks for benchmarks and stress tests.

Shaped like the paper's networks, only bigger: place-coded input groups that
emit one of ``n_tags`` sensor tags (every ``input_every``-th group), compute groups of every
activation (``wta`` groups too) and output function, a share of gated units,
behaviors at several levels (one of them disabled), and local links: each
unit reads from units up to ``window`` groups before it, and a few links run
back, so the network has cycles. As in a behavior network, a group reads
from a few groups near it, not from the whole network.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from app.model import Network, validate_network

_ACTIVATIONS = ("sum", "product", "max", "min", "wta")
_ACTIVATION_SHARE = (0.6, 0.1, 0.1, 0.1, 0.1)


def _output(rng: np.random.Generator) -> dict[str, Any]:
    fn = rng.choice(["identity", "linear", "threshold", "tanh", "relu", "piecewise"])
    if fn == "linear":
        return {"fn": "linear", "gain": round(float(rng.uniform(0.5, 2)), 3), "bias": round(float(rng.uniform(-0.2, 0.2)), 3)}
    if fn == "threshold":
        return {"fn": "threshold", "theta": round(float(rng.uniform(-0.5, 0.5)), 3)}
    if fn == "tanh":
        return {"fn": "tanh", "gain": round(float(rng.uniform(0.5, 3)), 3)}
    if fn == "piecewise":
        return {"fn": "piecewise", "points": [[-1, -1], [-0.2, 0], [0.2, 0], [1, 1]]}
    return {"fn": str(fn)}


def random_network_data(n_units: int, n_links: int, seed: int = 0, group_size: int = 15, input_every: int = 20,
                        window: int = 20, n_tags: int = 16, gated_share: float = 0.2, back_share: float = 0.02) -> dict[str, Any]:
    """Format-v1 data of a random network with about ``n_units`` units and ``n_links`` links."""
    rng = np.random.default_rng(seed)
    n_groups = max(2, -(-n_units // group_size))
    input_groups = set(range(0, n_groups, input_every))
    behaviors = [{"id": f"b{k}", "level": k + 1} for k in range(3)] + [{"id": "off", "level": 1, "enabled": False}]
    groups, units = [], []
    # Input groups share a few sensor tags, as a vehicle has a few kinds of sensor.
    tag_of = {g: f"sense{k % n_tags}" for k, g in enumerate(sorted(input_groups))}
    input_tags = sorted(set(tag_of.values()))
    for g in range(n_groups):
        is_input = g in input_groups
        gid = f"in{g}" if is_input else f"g{g}"
        group: dict[str, Any] = {"id": gid}
        if not is_input:
            group["behavior"] = behaviors[int(rng.integers(len(behaviors)))]["id"]
        groups.append(group)
        # The first compute groups take each activation once, so every kind is present.
        n_compute_groups = g - sum(1 for k in input_groups if k < g)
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

    n = len(units)
    compute = np.flatnonzero([u.get("kind") != "input" for u in units])
    pairs = np.zeros(0, dtype=np.int64)
    for _ in range(8):  # draw until there are enough distinct (source, target) pairs
        tgt = compute[rng.integers(0, compute.size, size=n_links)]
        reach = rng.integers(1, window * group_size + 1, size=tgt.size)
        back = rng.random(tgt.size) < back_share
        src = np.clip(np.where(back, tgt + reach, tgt - reach), 0, n - 1)
        pairs = np.unique(np.r_[pairs, src * n + tgt])
        if pairs.size >= n_links:
            break
    rng.shuffle(pairs)
    pairs = pairs[:n_links]
    weights = np.round(rng.uniform(-1, 1, size=pairs.size), 3)
    ids = [u["id"] for u in units]
    links = [{"source": ids[s], "target": ids[t], "weight": float(w)}
             for s, t, w in zip((pairs // n).tolist(), (pairs % n).tolist(), weights.tolist())]
    return {"format": "finegrain.network", "version": 1, "name": f"random-{n}-{len(links)}-seed{seed}",
            "behaviors": behaviors, "groups": groups, "units": units, "links": links}


def random_network(n_units: int, n_links: int, seed: int = 0, **kw: Any) -> Network:
    return validate_network(random_network_data(n_units, n_links, seed, **kw))
