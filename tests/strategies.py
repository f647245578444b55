"""Hypothesis strategies: random valid networks (as JSON data) and frames of inputs.

Weights, inputs and parameters are drawn from a grid of eighths so that sums
and products are exact; then a tie or a threshold is never decided by
rounding, which the spec leaves out of its contract.
"""

from __future__ import annotations

from hypothesis import settings
from hypothesis import strategies as st

FULL_EXAMPLES = 100  # hypothesis's default; the fast tier's profile has a tenth (tests/conftest.py)


def examples(n: int) -> int:
    """``n`` examples in the full run; in the fast tier as many fewer as its profile has (a tenth, at least 5)."""
    return max(5, n * settings.default.max_examples // FULL_EXAMPLES)


EIGHTHS = [k / 8 for k in range(-8, 9)]
grid = st.sampled_from(EIGHTHS)
wide_grid = st.sampled_from([k / 8 for k in range(-16, 17)])
ACTIVATIONS = ["sum", "product", "max", "min", "wta"]


@st.composite
def output_functions(draw):
    fn = draw(st.sampled_from(["identity", "linear", "threshold", "tanh", "relu", "piecewise", None]))
    if fn is None:
        return None
    if fn == "linear":
        return {"fn": fn, **draw(st.fixed_dictionaries({}, optional={"gain": wide_grid, "bias": grid}))}
    if fn == "threshold":
        params = {"theta": grid, "high": wide_grid, "low": wide_grid}
        return {"fn": fn, **draw(st.fixed_dictionaries({}, optional=params))}
    if fn == "tanh":
        return {"fn": fn, **draw(st.fixed_dictionaries({}, optional={"gain": wide_grid}))}
    if fn == "piecewise":
        xs = sorted(draw(st.sets(grid, min_size=2, max_size=5)))
        return {"fn": fn, "points": [[x, draw(wide_grid)] for x in xs]}
    return {"fn": fn}


@st.composite
def networks(draw, acyclic: bool | None = None, max_compute: int = 10, max_inputs: int = 4):
    """A valid network as data: inputs, compute units of every kind, gates, wta groups, behaviors."""
    if acyclic is None:
        acyclic = draw(st.booleans())
    n_in = draw(st.integers(1, max_inputs))
    n_comp = draw(st.integers(1, max_compute))
    behaviors = [{"id": f"b{k}", "level": k + 1, "enabled": draw(st.booleans())}
                 for k in range(draw(st.integers(0, 2)))]
    groups = []
    for k in range(3):
        g = {"id": f"g{k}"}
        if behaviors and draw(st.booleans()):
            g["behavior"] = draw(st.sampled_from(behaviors))["id"]
        groups.append(g)
    in_groups = [{"id": f"in{k}"} | ({"behavior": behaviors[0]["id"]} if behaviors and k == 0 else {})
                 for k in range(2)]
    groups += in_groups

    units, tags = [], []
    for k in range(n_in):
        u = {"id": f"i{k}", "kind": "input"}
        how = draw(st.sampled_from(["group", "tag", "own"]))
        if how == "group":
            u["group"] = draw(st.sampled_from(in_groups))["id"]
        elif how == "tag":
            u["tag"] = draw(st.sampled_from(["length", "obstacle", "movement"]))
        units.append(u)
        tags.append(u.get("tag") or u.get("group") or u["id"])
    tags = sorted(set(tags))
    gates = st.lists(st.sampled_from(tags), min_size=1, max_size=len(tags), unique=True)
    wta_gate: dict[str, list[str] | None] = {}
    for k in range(n_comp):
        u = {"id": f"c{k}"}
        act = draw(st.sampled_from(ACTIVATIONS + [None]))
        group = draw(st.sampled_from([None, "g0", "g1", "g2"]))
        if act == "wta" and group is None:
            group = "g0"
        if act is not None:
            u["activation"] = act
        if group is not None:
            u["group"] = group
        out = draw(output_functions())
        if out is not None:
            u["output"] = out
        if act == "wta":
            if group not in wta_gate:
                wta_gate[group] = draw(st.none() | gates)
            if wta_gate[group] is not None:
                u["update_on"] = list(reversed(wta_gate[group])) if draw(st.booleans()) else wta_gate[group]
        elif draw(st.integers(0, 2)) == 0:
            u["update_on"] = draw(gates)
        units.append(u)

    ids = [u["id"] for u in units]
    pairs = []
    for t in range(n_in, len(ids)):
        sources = list(range(0, t)) if acyclic else list(range(len(ids)))
        chosen = draw(st.lists(st.sampled_from(sources), max_size=5, unique=True)) if sources else []
        pairs += [(s, t) for s in chosen]
    pairs = draw(st.permutations(pairs))
    links = [{"source": ids[s], "target": ids[t], "weight": draw(grid)} for s, t in pairs]
    if acyclic is False:
        # Shuffle compute units among themselves: units order matters to the back-link search.
        order = draw(st.permutations(units[n_in:]))
        units = units[:n_in] + list(order)
    return {"format": "finegrain.network", "version": 1, "behaviors": behaviors, "groups": groups,
            "units": units, "links": links}


@st.composite
def frames(draw, net: dict, max_frames: int = 6):
    inputs = [u["id"] for u in net["units"] if u.get("kind") == "input"]
    out = []
    for _ in range(draw(st.integers(1, max_frames))):
        chosen = draw(st.lists(st.sampled_from(inputs), max_size=len(inputs), unique=True))
        out.append({"inputs": {i: draw(st.sampled_from([k / 8 for k in range(-12, 13)])) for i in chosen},
                    "steps": draw(st.integers(0, 4))})
    return out


@st.composite
def wta_loop_networks(draw, max_groups: int = 3, max_others: int = 5):
    """Networks built around ``wta`` groups with links inside a group (member to member) and loops out of a
    group and back into it through other units: the case where tags could circulate without the spec's rule."""
    n_in = draw(st.integers(1, 3))
    units = [{"id": f"i{k}", "kind": "input"} for k in range(n_in)]
    tags = [u["id"] for u in units]
    groups, members = [], []
    for g in range(draw(st.integers(1, max_groups))):
        groups.append({"id": f"w{g}"})
        gate = draw(st.none() | st.lists(st.sampled_from(tags), min_size=1, max_size=len(tags), unique=True))
        for k in range(draw(st.integers(2, 4))):
            u = {"id": f"w{g}.{k}", "group": f"w{g}", "activation": "wta"}
            if gate is not None:
                u["update_on"] = gate
            units.append(u)
            members.append((g, u["id"]))
    for k in range(draw(st.integers(0, max_others))):
        u = {"id": f"o{k}", "activation": draw(st.sampled_from(ACTIVATIONS[:4]))}
        if draw(st.integers(0, 2)) == 0:
            u["update_on"] = draw(st.lists(st.sampled_from(tags), min_size=1, max_size=len(tags), unique=True))
        units.append(u)
    computes = [u["id"] for u in units[n_in:]]
    pairs = set()
    for s in tags:  # every input feeds something
        pairs.add((s, draw(st.sampled_from(computes))))
    same_group = [(a, b) for ga, a in members for gb, b in members if ga == gb and a != b]
    pairs |= set(draw(st.lists(st.sampled_from(same_group), min_size=1, max_size=4)))
    # Loops: member -> other units -> a member of the same group.
    others = [u for u in computes if u.startswith("o")]
    for _ in range(draw(st.integers(0, 3)) if others else 0):
        g, start = draw(st.sampled_from(members))
        path = draw(st.lists(st.sampled_from(others), min_size=1, max_size=3, unique=True))
        end = draw(st.sampled_from([m for gg, m in members if gg == g]))
        chain = [start, *path, end]
        pairs |= set(zip(chain, chain[1:], strict=False))
    ids = tags + computes
    pairs |= set(draw(st.lists(st.tuples(st.sampled_from(ids), st.sampled_from(computes)), max_size=6)))
    pairs = draw(st.permutations(sorted(pairs)))
    links = [{"source": s, "target": t, "weight": draw(grid)} for s, t in pairs]
    order = draw(st.permutations(units[n_in:]))
    return {"format": "finegrain.network", "version": 1, "groups": groups, "units": units[:n_in] + list(order),
            "links": links}
