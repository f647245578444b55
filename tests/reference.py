"""A plain-Python reference of the spec's step semantics, written from the spec alone.

Slow and obvious on purpose: loops over units and links, Python floats and
sets. The vectorized engine is tested against it. It reads the network as
plain JSON data (dicts), not through the app's models.
"""

from __future__ import annotations

import math


def clip(v: float) -> float:
    return -1.0 if v < -1.0 else 1.0 if v > 1.0 else v


def apply_output(out: dict | None, a: float) -> float:
    out = out or {"fn": "identity"}
    fn = out["fn"]
    if fn == "identity":
        y = a
    elif fn == "linear":
        y = out.get("gain", 1) * a + out.get("bias", 0)
    elif fn == "threshold":
        y = out.get("high", 1) if a >= out.get("theta", 0) else out.get("low", 0)
    elif fn == "tanh":
        y = math.tanh(out.get("gain", 1) * a)
    elif fn == "relu":
        y = max(0.0, a)
    elif fn == "piecewise":
        pts = out["points"]
        if a <= pts[0][0]:
            y = pts[0][1]
        elif a >= pts[-1][0]:
            y = pts[-1][1]
        else:
            for (x0, y0), (x1, y1) in zip(pts, pts[1:], strict=False):
                if x0 <= a < x1:
                    # Linear between the two points, in np.interp's arithmetic (the spec leaves the last bit
                    # open; the engine and this reference agree on it so thresholds downstream agree too).
                    y = y0 if a == x0 else (y1 - y0) / (x1 - x0) * (a - x0) + y0
                    break
    else:
        raise ValueError(fn)
    return clip(float(y))


def back_links(net: dict) -> set[int]:
    """Indices of back links: recursive depth-first search exactly as the spec words it.

    The ``wta`` units of one group are one node: visited together, on the path
    together, their outgoing links taken member by member in units order.
    """
    ids = [u["id"] for u in net["units"]]
    node = {i: i for i in ids}
    members: dict[str, list[str]] = {i: [i] for i in ids}
    first: dict[str, str] = {}
    for u in net["units"]:
        if u.get("kind") != "input" and u.get("activation") == "wta":
            head = first.setdefault(u["group"], u["id"])
            node[u["id"]] = head
            if head != u["id"]:
                members[head].append(u["id"])
                del members[u["id"]]
    out: dict[str, list[int]] = {i: [] for i in ids}
    for k, link in enumerate(net["links"]):
        out[link["source"]].append(k)
    visited: set[str] = set()
    path: set[str] = set()
    back: set[int] = set()

    def visit(n: str) -> None:
        visited.add(n)
        path.add(n)
        for m in members[n]:
            for k in out[m]:
                v = node[net["links"][k]["target"]]
                if v in path:
                    back.add(k)
                elif v not in visited:
                    visit(v)
        path.discard(n)

    for u in net["units"]:
        if u.get("kind") == "input" and u["id"] not in visited:
            visit(u["id"])
    return back


class Reference:
    def __init__(self, net: dict):
        self.net = net
        self.units = net["units"]
        self.ids = [u["id"] for u in self.units]
        self.A = {i: 0.0 for i in self.ids}
        self.O = {i: 0.0 for i in self.ids}
        self.T: dict[str, set[str]] = {i: set() for i in self.ids}
        self.back = back_links(net)
        disabled = {b["id"] for b in net.get("behaviors", []) if not b.get("enabled", True)}
        gb = {g["id"]: g.get("behavior") for g in net.get("groups", [])}
        self.held = {u["id"]: gb.get(u.get("group")) in disabled for u in self.units}
        self.incoming: dict[str, list[int]] = {i: [] for i in self.ids}
        for k, link in enumerate(net["links"]):
            self.incoming[link["target"]].append(k)

    def tag_of(self, u: dict) -> str:
        return u.get("tag") or u.get("group") or u["id"]

    def set_input(self, uid: str, v: float) -> None:
        u = self.units[self.ids.index(uid)]
        assert u.get("kind") == "input"
        self.A[uid] = clip(float(v))
        self.O[uid] = 0.0 if self.held[uid] else self.A[uid]
        self.T[uid] = {self.tag_of(u)}

    def step(self) -> None:
        links = self.net["links"]
        A, O, T = dict(self.A), dict(self.O), {i: set() for i in self.ids}  # noqa: E741 (the spec's names)
        xs, ins, updates = {}, {}, {}
        for u in self.units:
            j = u["id"]
            if u.get("kind") == "input":
                continue
            xs[j] = [self.O[links[k]["source"]] * links[k]["weight"] for k in self.incoming[j]]
            received: set[str] = set()
            for k in self.incoming[j]:
                if k not in self.back:
                    received |= self.T[links[k]["source"]]
            ins[j] = received
            gate = u.get("update_on")
            updates[j] = gate is None or bool(received & set(gate))
        # wta groups: update together, pass on the union, one winner.
        groups: dict[str, list[dict]] = {}
        for u in self.units:
            if u.get("kind") != "input" and u.get("activation") == "wta":
                groups.setdefault(u["group"], []).append(u)
        for members in groups.values():
            ids = [m["id"] for m in members]
            if any(updates[i] for i in ids):
                union = set().union(*(ins[i] for i in ids))
                scores = [sum(xs[i]) for i in ids]
                best = max(scores)
                winner = scores.index(best)
                for k, m in enumerate(members):
                    i = m["id"]
                    updates[i] = True
                    ins[i] = union
                    A[i] = 1.0 if k == winner else 0.0
                    O[i] = apply_output(m.get("output"), A[i])
        for u in self.units:
            j = u["id"]
            if u.get("kind") == "input" or not updates[j]:
                continue
            act = u.get("activation", "sum")
            x = xs[j]
            if act != "wta":
                if not x:
                    a = 0.0
                elif act == "sum":
                    a = 0.0
                    for v in x:
                        a += v
                elif act == "product":
                    a = 1.0
                    for v in x:
                        a *= v
                elif act == "max":
                    a = max(x)
                else:
                    a = min(x)
                A[j] = clip(a)
                O[j] = apply_output(u.get("output"), A[j])
            T[j] = set(ins[j])
        for j in self.ids:
            if self.held[j]:
                O[j] = 0.0
        self.A, self.O, self.T = A, O, T

    def emitting(self) -> dict[str, list[str]]:
        return {i: sorted(t) for i, t in self.T.items() if t}
