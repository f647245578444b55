"""Compile a validated network into flat numpy arrays that the engine steps.

Like nengo's build step: the model stays plain data, and everything the step
needs (gather indices, segment starts, gate masks, back links) is computed
once here, so that a step is a fixed, short sequence of array operations.
"""

from __future__ import annotations

import itertools
import operator
from dataclasses import dataclass, field
from typing import cast, get_args

import numpy as np

from finegrain.model import Identity, Linear, Network, Piecewise, Relu, Tanh, Threshold, link_ends, without_cyclic_gc
from finegrain.model.constants import ARBITRATIONS

from .kernel import back_link_search
from .segments import SegmentReduce, plan_by_target, stable_order

# Links are laid out in one contiguous block per activation class (wta scores are sums).
# Activations by code (None: sum, the default), and each code's class.
_ACTIVATION_CODE = {None: 0, "sum": 0, "product": 1, "max": 2, "min": 3, "wta": 4}
_WTA = 4
_CLASS_OF_CODE = np.array([0, 1, 2, 3, 0], dtype=np.intp)
_CLASS_UFUNC = (np.add, np.multiply, np.maximum, np.minimum)


@dataclass(frozen=True)
class OutputOp:
    """One output function over the units ``units``, with per-unit parameter arrays."""

    fn: str
    units: np.ndarray
    params: dict[str, np.ndarray | bool]  # piecewise's "safe" is a flag


@dataclass(frozen=True)
class WtaGroups:
    """The ``wta`` units of every group, group by group in index order."""

    units: np.ndarray  # unit index, grouped
    starts: np.ndarray  # first position of each group in ``units``
    segment: np.ndarray  # for each position, the group's segment number
    position: np.ndarray  # 0 .. len(units)-1
    group_ids: tuple[str, ...]




class CompileError(ValueError):
    """The network cannot be compiled as asked (for example, priority arbitration without a fusion group)."""


@dataclass(frozen=True)
class PriorityArbitration:
    """Subsumption-style arbitration over the fusion group (the paper's Figure 5).

    Each behavior's preference for choice k is the sum of what its units send
    to fusion unit k. Each behavior reduces that to its single best choice
    (ties: lowest index). The highest-ranked *active* behavior's best choice
    is the command: that fusion unit gets 1, the others 0 (when none is
    active, the lowest-ranked behavior's, as an uninhibited line passes).
    """

    fusion_units: np.ndarray  # the fusion group's units in index order
    link_source: np.ndarray  # links into the fusion group: source unit
    link_weight: np.ndarray
    link_row: np.ndarray  # the source's behavior (row) and the target's place (column)
    link_col: np.ndarray
    behaviors: tuple[str, ...]  # by rank, highest first
    best_above: np.ndarray  # per behavior: active when its best preference > this (nan: rule unused)
    center_below: np.ndarray  # per behavior: active when its preference at the center choice < this
    enabled: np.ndarray  # per behavior: a disabled behavior is never active and never commands
    center: int


def _priority(net: Network, disabled: np.ndarray) -> PriorityArbitration:
    arb = (net.meta or {}).get("arbitration") or {}
    gid = arb.get("fusion_group")
    if not isinstance(gid, str) or not net.group_units(gid):
        raise CompileError("priority arbitration needs meta.arbitration.fusion_group naming a group of units "
                           f"(got {gid!r})")
    index = net.unit_index()
    fusion = [index[u.id] for u in net.group_units(gid)]
    col_of = {u: k for k, u in enumerate(fusion)}
    group_behavior: dict[str | None, str | None] = {g.id: g.behavior for g in net.groups}  # by a unit's group
    by_id = {b.id: b for b in net.behaviors}
    links = [(index[link.source], col_of[index[link.target]], link.weight) for link in net.links
             if index[link.target] in col_of]
    names = sorted({group_behavior.get(net.units[s].group) or "(no behavior)" for s, _, _ in links})

    def rank(name: str) -> float:
        b = by_id.get(name)
        if b is None:
            return -1.0
        return float(((b.meta or {}).get("priority") or {}).get("rank", b.level))

    names.sort(key=lambda n: (-rank(n), n))
    best_above, center_below = np.full(len(names), np.nan), np.full(len(names), np.nan)
    for r, name in enumerate(names):
        rule = (((by_id[name].meta or {}).get("priority") or {}).get("active") if name in by_id else None) or {}
        when, threshold = rule.get("when", "best_above"), float(rule.get("threshold", 0.0))
        if when == "center_below":
            center_below[r] = threshold
        elif when == "best_above":
            best_above[r] = threshold
        else:
            raise CompileError(f"behavior {name!r}: meta.priority.active.when must be 'best_above' or "
                               f"'center_below', not {when!r}")
    heads = (net.meta or {}).get("headings_deg")
    center = (min(range(len(fusion)), key=lambda k: abs(heads[k]))
              if isinstance(heads, list) and len(heads) == len(fusion) else len(fusion) // 2)
    row_of = {n: r for r, n in enumerate(names)}
    return PriorityArbitration(
        fusion_units=np.array(fusion, dtype=np.intp),
        link_source=np.array([s for s, _, _ in links], dtype=np.intp),
        # What a disabled behavior's unit sends is 0, as in the value pass.
        link_weight=np.array([0.0 if disabled[s] else w for s, _, w in links], dtype=float),
        link_row=np.array([row_of[group_behavior.get(net.units[s].group) or "(no behavior)"] for s, _, _ in links],
                          dtype=np.intp),
        link_col=np.array([c for _, c, _ in links], dtype=np.intp),
        behaviors=tuple(names),
        best_above=best_above,
        center_below=center_below,
        enabled=np.array([name not in by_id or by_id[name].enabled for name in names], dtype=bool),
        center=center,
    )


@dataclass(frozen=True)
class CompiledNetwork:
    """A network as arrays. Unit ``i`` is ``network.units[i]``; link ``l`` is ``network.links[l]``."""

    network: Network
    unit_ids: tuple[str, ...]
    index: dict[str, int]
    is_input: np.ndarray
    compute_ungated: np.ndarray  # compute units that update every step
    quiet_keep: np.ndarray  # units that keep their state in a step with no tag in flight
    unlinked_compute: np.ndarray  # compute units without incoming links (activation 0)
    disabled: np.ndarray  # units of a disabled behavior: output held at 0
    disabled_units: np.ndarray
    # tags: bit b of word w is tag_names[64*w + b]
    tag_names: tuple[str, ...]
    n_words: int
    input_tag: np.ndarray  # per unit: index into tag_names of the tag it emits (-1 for compute)
    gated_units: np.ndarray  # compute units with update_on
    gate_of_gated: np.ndarray  # (n_words, len(gated_units)) their update_on masks
    # links in file order
    link_source: np.ndarray
    link_target: np.ndarray
    link_weight: np.ndarray
    back_link: np.ndarray
    # value pass: links laid out by activation class, each block as its reduction wants (segments.py)
    value_source: np.ndarray
    value_weight: np.ndarray
    activation_ops: tuple[SegmentReduce, ...]
    gather_once: bool  # every op uses the reduceat layout: gather all links in one call
    affine: Affine
    output_ops: tuple[OutputOp, ...]
    wta: WtaGroups | None
    arbitration: str
    priority: PriorityArbitration | None
    # tag pass over forward links: by source (sparse) and by target (dense)
    fwd_ptr: np.ndarray
    fwd_count: np.ndarray
    fwd_source: np.ndarray
    fwd_target: np.ndarray
    fwd_reduce: SegmentReduce
    fwd_reduce_source: np.ndarray
    # Layouts derived on demand by other steppers (the compiled kernel's), kept with the network
    # (init=False: dataclasses.replace starts a new one, so a changed network never shares it).
    kernel_cache: dict = field(default_factory=dict, init=False, compare=False, repr=False)

    @property
    def n_units(self) -> int:
        return len(self.unit_ids)

    @property
    def n_compute(self) -> int:
        return int(self.n_units - self.is_input.sum())

    def tag_bit(self, tag: str) -> tuple[int, np.uint64]:
        t = self.tag_names.index(tag)
        return t // 64, np.uint64(1) << np.uint64(t % 64)


def find_back_links(n_units: int, inputs: list[int], source: np.ndarray, target: np.ndarray,
                    node: np.ndarray | None = None, by_source: np.ndarray | None = None) -> np.ndarray:
    """The spec's depth-first search: from each unvisited input in units order, links in file order.

    ``node`` maps each unit to the search node it belongs to (default: itself):
    the ``wta`` units of one group are one node, the first member's index,
    whose outgoing links are taken member by member in units order, each
    member's in file order. A link to a node on the current search path is a
    back link; every other link (and every link the search never takes) is a
    forward link. Iterative (``kernel.back_link_search``, compiled), so that deep networks do not exhaust a stack.
    ``by_source``: the links ordered by source, each source's in file order, if
    the caller has it (``stable_order(source, n_units)``).
    """
    if by_source is None:
        by_source = stable_order(source, max(1, n_units))
    if node is None:
        node = np.arange(n_units, dtype=np.intp)
    # Outgoing links by source node, then source unit (units order), then file order: the by-source order with
    # each unit's run of links moved to its place among the units ordered by (node, unit). No sort of the links.
    unit_order = stable_order(node, max(1, n_units))
    if np.array_equal(unit_order, np.arange(n_units)):
        order = by_source
    else:
        degree = np.bincount(source, minlength=n_units)
        run_start = np.r_[0, np.cumsum(degree)[:-1]]
        run = degree[unit_order]
        shift = run_start[unit_order] - np.r_[0, np.cumsum(run)[:-1]]
        order = by_source[np.arange(by_source.size) + np.repeat(shift, run)]
    ptr = np.r_[0, np.cumsum(np.bincount(node[source], minlength=n_units))]
    # The links' target nodes gathered in search order first (one vectorized gather): the search then reads
    # them in sequence instead of at random.
    in_order = back_link_search(np.asarray(inputs, dtype=np.int64), node.astype(np.int64, copy=False),
                                ptr.astype(np.int64, copy=False), np.arange(order.size, dtype=np.int64),
                                node[target[order]].astype(np.int64, copy=False))
    back = np.empty(order.size, dtype=bool)
    back[order] = in_order
    return back


def search_nodes(net: Network) -> np.ndarray:
    """Each unit's node for the back-link search: a group's ``wta`` units share their first member's index."""
    cols = _UnitColumns.of(net.units)
    return _search_nodes(cols.n, _wta_members(cols, _activation_codes(cols)))


def _search_nodes(n: int, members: tuple[np.ndarray, np.ndarray, tuple[str, ...]]) -> np.ndarray:
    node = np.arange(n, dtype=np.intp)
    wta, seg, _ = members
    if wta.size:
        _, first = np.unique(seg, return_index=True)  # each group's first member in units order
        node[wta] = wta[first][seg]
    return node


@dataclass(frozen=True)
class _UnitColumns:
    """The unit fields the compile reads, one list per field in units order.

    Read once, one field at a time: reading attributes of 100,000 pydantic
    models costs about 70 ns each, so every further pass over the units used to
    add a few milliseconds.
    """

    ids: list[str]
    group: list[str | None]
    activation: list[str | None]
    output: list
    update_on: list[list[str] | None]

    @property
    def n(self) -> int:
        return len(self.ids)

    @classmethod
    def of(cls, units: list) -> _UnitColumns:
        return cls(*(list(map(operator.attrgetter(name), units)) for name in
                     ("id", "group", "activation", "output", "update_on")))


def _activation_codes(cols: _UnitColumns) -> np.ndarray:
    return np.fromiter(map(_ACTIVATION_CODE.__getitem__, cols.activation), dtype=np.intp, count=cols.n)


def _wta_members(cols: _UnitColumns, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """The ``wta`` units in units order, each one's group number (groups in order of their first member), and
    the group ids."""
    # Input units have no activation (a rule), so this is every compute unit with wta.
    wta = np.flatnonzero(codes == _WTA)
    groups = [cols.group[i] for i in wta.tolist()]  # validated: a wta unit belongs to a group
    number = {g: k for k, g in enumerate(dict.fromkeys(groups))}
    seg = np.fromiter(map(number.__getitem__, groups), dtype=np.intp, count=len(groups))
    return wta, seg, cast(tuple[str, ...], tuple(number))


# Each output function's model class and its name (its ``fn`` literal): the class is in the object's header,
# so grouping by it reads no field of 100,000 scattered objects.
_FN_OF_CLASS: dict[type, str] = {cls: get_args(cls.model_fields["fn"].annotation)[0]
                                 for cls in (Identity, Linear, Threshold, Tanh, Relu, Piecewise)}


def _by_output_fn(cols: _UnitColumns) -> dict[str, np.ndarray]:
    """Units by the name of their output function, for those that give one (input units give none), in order
    of each function's first unit."""
    classes = list(map(type, cols.output))
    code = {cls: k for k, cls in enumerate(dict.fromkeys(classes))}
    codes = np.fromiter(map(code.__getitem__, classes), dtype=np.intp, count=len(classes))
    by_fn: dict[str, np.ndarray] = {}
    for cls, k in code.items():
        if cls is not type(None):
            units = np.flatnonzero(codes == k)
            by_fn[_FN_OF_CLASS.get(cls) or cols.output[units[0]].fn] = units
    return by_fn


@dataclass(frozen=True)
class Affine:
    """``max(gain*A + bias, floor)`` over all units at once: identity, linear and relu.

    Each array is None when it changes nothing (all gains 1, biases 0, floors -inf),
    so a network of sums and identities pays no call for them.
    """

    gain: np.ndarray | None
    bias: np.ndarray | None
    floor: np.ndarray | None


def _numbers(outs: list, name: str) -> np.ndarray:
    """The number field ``name`` of each of the output functions ``outs``, as floats."""
    return np.fromiter(map(operator.attrgetter(name), outs), dtype=float, count=len(outs))


def _affine(cols: _UnitColumns, by_fn: dict[str, np.ndarray]) -> Affine:
    n = cols.n
    gain, bias, floor = np.ones(n), np.zeros(n), np.full(n, -np.inf)
    linear = by_fn.get("linear", np.zeros(0, dtype=np.intp))
    outs = [cols.output[i] for i in linear.tolist()]
    gain[linear] = _numbers(outs, "gain")
    bias[linear] = _numbers(outs, "bias")
    floor[by_fn.get("relu", np.zeros(0, dtype=np.intp))] = 0.0
    return Affine(
        gain if (gain != 1).any() else None,
        bias if (bias != 0).any() else None,
        floor if (floor != -np.inf).any() else None,
    )


# Piecewise units that share one curve run as one np.interp call; beyond this many distinct
# curves (or with y so large that a slope could overflow) they run padded, all at once.
_MAX_SHARED_CURVES = 8
_INTERP_SAFE_Y = 1e150


def _output_ops(cols: _UnitColumns, by_fn: dict[str, np.ndarray]) -> tuple[OutputOp, ...]:
    """The output functions that the affine pass does not cover."""
    ops = []
    for fn, idx in by_fn.items():  # in order of the first unit, as before
        if fn not in ("threshold", "tanh", "piecewise"):
            continue
        units = idx.astype(np.intp, copy=False)
        outs = [cols.output[i] for i in idx.tolist()]
        if fn == "threshold":
            ops.append(OutputOp(fn, units, {k: _numbers(outs, k) for k in ("theta", "high", "low")}))
        elif fn == "tanh":
            ops.append(OutputOp(fn, units, {"gain": _numbers(outs, "gain")}))
        else:
            ops.extend(_piecewise_ops(idx.tolist(), outs))
    return tuple(ops)


def _piecewise_ops(idx: list[int], outs: list) -> list[OutputOp]:
    curves: dict[tuple, list[int]] = {}
    for i, o in zip(idx, outs, strict=True):
        curves.setdefault(tuple(map(tuple, o.points)), []).append(i)
    safe = all(abs(y) < _INTERP_SAFE_Y for pts in curves for _, y in pts)
    if safe and len(curves) <= _MAX_SHARED_CURVES:
        return [OutputOp("interp", np.array(units, dtype=np.intp),
                         {"xp": np.array([p[0] for p in pts], float), "fp": np.array([p[1] for p in pts], float)})
                for pts, units in curves.items()]
    # Pad every unit's points to the longest list by repeating its last point.
    width = max(len(o.points) for o in outs)
    pad = [o.points + [o.points[-1]] * (width - len(o.points)) for o in outs]
    xs = np.ascontiguousarray(np.array([[p[0] for p in pts] for pts in pad], float).T)
    ys = np.ascontiguousarray(np.array([[p[1] for p in pts] for pts in pad], float).T)
    last = np.array([len(o.points) - 2 for o in outs], dtype=np.intp)
    params: dict[str, np.ndarray | bool] = {"xs": xs, "ys": ys, "last": last,
                                            "flat": np.arange(len(outs), dtype=np.intp), "safe": safe}
    return [OutputOp("piecewise", np.array(idx, dtype=np.intp), params)]


def _wta_groups(members: tuple[np.ndarray, np.ndarray, tuple[str, ...]]) -> WtaGroups | None:
    wta, seg, group_ids = members
    if not wta.size:
        return None
    order = stable_order(seg, len(group_ids))  # group by group, each in units order
    seg = seg[order]
    starts = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]])
    return WtaGroups(
        units=wta[order].astype(np.intp, copy=False),
        starts=starts,
        segment=seg,
        position=np.arange(seg.size, dtype=np.intp),
        group_ids=group_ids,
    )


def compile_network(net: Network, layout: str | None = None, arbitration: str = "fusion") -> CompiledNetwork:
    """Turn a validated ``Network`` into the arrays one engine step runs on.

    ``arbitration``: ``"fusion"`` (the network as written: TURN CHOICES sums
    every behavior's votes) or ``"priority"`` (the subsumption baseline, see
    ``PriorityArbitration``; the file is not changed). ``layout`` forces every
    per-target reduction to ``"reduceat"`` or ``"columns"`` (see
    ``segments.py``); by default each picks the faster.
    """
    if arbitration not in ARBITRATIONS:
        raise CompileError(f"arbitration must be one of {', '.join(ARBITRATIONS)}, not {arbitration!r}")
    if layout not in (None, "reduceat", "columns"):
        raise CompileError(f"layout must be None, 'reduceat' or 'columns', not {layout!r}")
    with without_cyclic_gc():
        return _compile(net, layout, arbitration)


def _disabled(net: Network, cols: _UnitColumns) -> np.ndarray:
    """Per unit: whether it is in a group of a disabled behavior."""
    disabled_behaviors = {b.id for b in net.behaviors if not b.enabled}
    if not disabled_behaviors:
        return np.zeros(cols.n, dtype=bool)
    off_groups = {g.id for g in net.groups if g.behavior in disabled_behaviors}
    return np.fromiter(map(off_groups.__contains__, cols.group), dtype=bool, count=cols.n)


def _tags_and_gates(units: list, cols: _UnitColumns, inputs: np.ndarray) -> tuple[tuple[str, ...], np.ndarray,
                                                                                  np.ndarray, np.ndarray]:
    """The tags (sorted), each input's tag (-1 for compute units), which units are gated, and the gate masks
    (n_words, units)."""
    n = cols.n
    emitted = [units[i].emitted_tag for i in inputs.tolist()]
    tag_names = tuple(sorted(set(emitted)))
    tag_of = {t: k for k, t in enumerate(tag_names)}
    n_words = max(1, -(-len(tag_names) // 64))
    input_tag = np.full(n, -1, dtype=np.intp)
    input_tag[inputs] = np.fromiter(map(tag_of.__getitem__, emitted), dtype=np.intp, count=len(emitted))
    # Input units have no update_on (a rule): these are the gated compute units. Their masks: one bit per
    # (unit, tag) pair, set all at once.
    gated = np.fromiter(map(operator.is_not, cols.update_on, itertools.repeat(None)), dtype=bool, count=n)
    gated_units = np.flatnonzero(gated)
    lists = [cols.update_on[i] or () for i in gated_units.tolist()]
    counts = np.fromiter(map(len, lists), dtype=np.intp, count=len(lists))
    k = np.fromiter(map(tag_of.__getitem__, itertools.chain.from_iterable(lists)), dtype=np.intp,
                    count=int(counts.sum()))
    gate = np.zeros((n_words, n), dtype=np.uint64)
    np.bitwise_or.at(gate, (k // 64, np.repeat(gated_units, counts)), np.uint64(1) << (k % 64).astype(np.uint64))
    return tag_names, input_tag, gated, gate


def _value_plans(class_by_tgt: np.ndarray, by_tgt: np.ndarray, tgt: np.ndarray, tgt_by: np.ndarray,
                 layout: str | None) -> tuple[list[SegmentReduce], np.ndarray]:
    """The value pass: one block of links per activation class, each laid out for its reduction, and the links
    in that order (``by_tgt``: the links by target; ``class_by_tgt``, ``tgt_by``: their target's class and
    target)."""
    ops, orders, lo = [], [], 0
    for cls, ufunc in enumerate(_CLASS_UFUNC):
        mask = class_by_tgt == cls
        ids = by_tgt[mask]
        if ids.size:
            op, order = plan_by_target(ufunc, ids, tgt, lo, layout, tgt_by[mask])
            ops.append(op)
            orders.append(order)
            lo += order.size
    return ops, np.concatenate(orders) if orders else np.zeros(0, dtype=np.intp)


def _compile(net: Network, layout: str | None, arbitration: str) -> CompiledNetwork:
    units = net.units
    cols = _UnitColumns.of(units)
    n = cols.n
    index = dict(zip(cols.ids, range(n), strict=True))  # net.unit_index(), without a Python loop
    # Input units have no activation (a rule): only the units without one need their kind read.
    no_activation = np.fromiter(map(operator.is_, cols.activation, itertools.repeat(None)), dtype=bool, count=n)
    is_input = np.zeros(n, dtype=bool)
    maybe = np.flatnonzero(no_activation)
    is_input[maybe] = [units[i].kind == "input" for i in maybe.tolist()]

    disabled = _disabled(net, cols)
    inputs = np.flatnonzero(is_input)
    tag_names, input_tag, gated, gate = _tags_and_gates(units, cols, inputs)
    n_words, gated_units = gate.shape[0], np.flatnonzero(gated)

    ends = link_ends(net)
    src, tgt, w = ends.source, ends.target, ends.weight
    # Two sorts of the links serve every layout below: by target and by source, each in file order within.
    by_tgt = stable_order(tgt, max(1, n))
    by_src = stable_order(src, max(1, n))
    codes = _activation_codes(cols)
    members = _wta_members(cols, codes)
    back = find_back_links(n, inputs.tolist(), src, tgt, _search_nodes(n, members), by_src)

    tgt_by = tgt[by_tgt]
    ops, value_order = _value_plans(_CLASS_OF_CODE[codes][tgt_by], by_tgt, tgt, tgt_by, layout)

    # Tag pass: only forward links carry tags.
    by_src = by_src[~back[by_src]]
    # Forward links per source: all of them less the few back links (no gather of every link).
    fwd_ptr = np.r_[0, np.cumsum(np.bincount(src, minlength=n) - np.bincount(src[back], minlength=n))]
    fwd_ptr = fwd_ptr.astype(np.intp)
    fwd_count = np.diff(fwd_ptr)
    value_source = src[value_order]
    # What a disabled behavior's unit sends is held at 0: its outgoing links carry nothing.
    value_weight = w[value_order]
    value_weight[disabled[value_source]] = 0.0
    forward = ~back[by_tgt]
    fwd_reduce, fwd_order = plan_by_target(np.bitwise_or, by_tgt[forward], tgt, 0, layout, tgt_by[forward])

    by_fn = _by_output_fn(cols)
    return CompiledNetwork(
        network=net,
        unit_ids=tuple(cols.ids),
        index=index,
        is_input=is_input,
        compute_ungated=~is_input & ~gated,
        quiet_keep=np.flatnonzero(is_input | gated),
        unlinked_compute=np.flatnonzero(~is_input & (np.bincount(tgt, minlength=n) == 0)),
        disabled=disabled,
        disabled_units=np.flatnonzero(disabled),
        tag_names=tag_names,
        n_words=n_words,
        input_tag=input_tag,
        gated_units=gated_units,
        gate_of_gated=gate[:, gated],
        link_source=src,
        link_target=tgt,
        link_weight=w,
        back_link=back,
        value_source=value_source,
        value_weight=value_weight,
        activation_ops=tuple(ops),
        gather_once=all(op.starts is not None for op in ops),
        affine=_affine(cols, by_fn),
        output_ops=_output_ops(cols, by_fn),
        wta=_wta_groups(members),
        arbitration=arbitration,
        priority=_priority(net, disabled) if arbitration == "priority" else None,
        fwd_ptr=fwd_ptr,
        fwd_count=fwd_count,
        fwd_source=np.repeat(np.arange(n, dtype=np.intp), fwd_count),  # src[by_src], without the gather
        fwd_target=tgt[by_src],
        fwd_reduce=fwd_reduce,
        fwd_reduce_source=src[fwd_order],
    )
