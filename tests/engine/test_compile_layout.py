"""``compile_network``'s arrays against a plain construction from their definitions, unit by unit and link by
link in Python: the vectorized compile (shared sorts, counting orders, scatters, columns read once) must lay
out exactly these."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from finegrain.build.random_network import random_network_data
from finegrain.engine import compile_network
from finegrain.engine.kernel import column_layout
from finegrain.engine.segments import plan_by_target, stable_order
from finegrain.model import validate_network

from ..reference import back_links
from ..strategies import examples, networks, wta_loop_networks

SETTINGS = settings(max_examples=examples(150), deadline=None, suppress_health_check=[HealthCheck.too_slow])
CLASS = {None: 0, "sum": 0, "wta": 0, "product": 1, "max": 2, "min": 3}


def _equal(a: np.ndarray, expected: list, dtype, what: str) -> None:
    assert a.dtype == np.dtype(dtype), f"{what}: dtype {a.dtype}"
    assert a.tolist() == list(expected), what


def _plan(plan, links: list[int], target: list[int], layout: str) -> list[int]:
    """Check one reduction plan over ``links`` (file order) against its definition; the links in its order."""
    by_target: dict[int, list[int]] = {}
    for link in links:
        by_target.setdefault(target[link], []).append(link)
    targets = sorted(by_target)
    if not links:
        assert plan.lo == plan.hi and plan.targets.size == 0
        return []
    if layout == "reduceat":
        _equal(plan.targets, targets, np.intp, "targets")
        order = [link for t in targets for link in by_target[t]]
        starts, at = [], 0
        for t in targets:
            starts.append(at)
            at += len(by_target[t])
        _equal(plan.starts, starts, np.intp, "starts")
        return order
    assert plan.starts is None
    ranked = sorted(targets, key=lambda t: -len(by_target[t]))  # stable: ties by target
    _equal(plan.targets, ranked, np.intp, "targets by falling degree")
    order: list[int] = []
    columns = []
    for k in range(len(by_target[ranked[0]])):
        col = [by_target[t][k] for t in ranked if len(by_target[t]) > k]
        columns.append((plan.lo + len(order), len(col)))
        order += col
    assert list(plan.columns) == columns
    return order


def check_layout(data: dict, layout: str) -> None:
    net = validate_network(data)
    c = compile_network(net, layout=layout)
    units, links = data["units"], data["links"]
    index = {u["id"]: i for i, u in enumerate(units)}
    assert c.index == index and c.unit_ids == tuple(index)
    src = [index[link["source"]] for link in links]
    tgt = [index[link["target"]] for link in links]
    _equal(c.link_source, src, np.intp, "link_source")
    _equal(c.link_target, tgt, np.intp, "link_target")
    assert c.link_weight.tolist() == [float(link["weight"]) for link in links]
    back = back_links(data)
    assert c.back_link.tolist() == [k in back for k in range(len(links))]

    is_input = [u.get("kind") == "input" for u in units]
    assert c.is_input.tolist() == is_input
    off = {b["id"] for b in data.get("behaviors", []) if b.get("enabled") is False}
    off_groups = {g["id"] for g in data.get("groups", []) if g.get("behavior") in off}
    disabled = [u.get("group") in off_groups for u in units]
    assert c.disabled.tolist() == disabled
    tags = sorted({u.get("tag") or u.get("group") or u["id"] for u in units if u.get("kind") == "input"})
    assert c.tag_names == tuple(tags)
    _equal(c.input_tag, [tags.index(u.get("tag") or u.get("group") or u["id"]) if is_input[i] else -1
                         for i, u in enumerate(units)], np.intp, "input_tag")
    gated = [i for i, u in enumerate(units) if u.get("update_on") is not None]
    _equal(c.gated_units, gated, np.intp, "gated_units")
    for col, i in enumerate(gated):
        mask = [0] * c.n_words
        for t in units[i]["update_on"]:
            mask[tags.index(t) // 64] |= 1 << (tags.index(t) % 64)
        assert c.gate_of_gated[:, col].tolist() == mask, f"gate of unit {i}"
    _equal(c.quiet_keep, [i for i in range(len(units)) if is_input[i] or i in gated], np.intp, "quiet_keep")
    _equal(c.unlinked_compute, [i for i in range(len(units)) if not is_input[i] and i not in tgt], np.intp,
           "unlinked_compute")

    # Value pass: one block per activation class, in class order.
    order: list[int] = []
    ops = iter(c.activation_ops)
    for cls in range(4):
        ids = [k for k in range(len(links)) if CLASS[units[tgt[k]].get("activation")] == cls]
        if ids:
            op = next(ops)
            assert (op.lo, op.hi) == (len(order), len(order) + len(ids))
            order += _plan(op, ids, tgt, layout)
    assert next(ops, None) is None
    _equal(c.value_source, [src[k] for k in order], np.intp, "value_source")
    assert c.value_weight.tolist() == [0.0 if disabled[src[k]] else float(links[k]["weight"]) for k in order]

    # Tag pass over forward links: by source (file order within), and planned by target.
    fwd = [k for k in range(len(links)) if k not in back]
    by_src = sorted(fwd, key=lambda k: src[k])
    _equal(c.fwd_source, [src[k] for k in by_src], np.intp, "fwd_source")
    _equal(c.fwd_target, [tgt[k] for k in by_src], np.intp, "fwd_target")
    _equal(c.fwd_ptr, [sum(1 for k in fwd if src[k] < u) for u in range(len(units) + 1)], np.intp, "fwd_ptr")
    _equal(c.fwd_count, [sum(1 for k in fwd if src[k] == u) for u in range(len(units))], np.intp, "fwd_count")
    _equal(c.fwd_reduce_source, [src[k] for k in _plan(c.fwd_reduce, fwd, tgt, layout)], np.intp,
           "fwd_reduce_source")

    # wta groups: group by group in order of their first member, each in units order.
    wta = [i for i, u in enumerate(units) if u.get("activation") == "wta"]
    if not wta:
        assert c.wta is None
        return
    groups = list(dict.fromkeys(units[i]["group"] for i in wta))
    members = sorted(wta, key=lambda i: groups.index(units[i]["group"]))
    assert c.wta is not None and c.wta.group_ids == tuple(groups)
    _equal(c.wta.units, members, np.intp, "wta units")
    _equal(c.wta.segment, [groups.index(units[i]["group"]) for i in members], np.intp, "wta segment")


@SETTINGS
@given(data=networks(), layout=st.sampled_from(["reduceat", "columns"]))
def test_random_networks_compile_to_their_definition(data, layout):
    check_layout(data, layout)


@SETTINGS
@given(data=wta_loop_networks(), layout=st.sampled_from(["reduceat", "columns"]))
def test_wta_loop_networks_compile_to_their_definition(data, layout):
    check_layout(data, layout)


@pytest.mark.parametrize("layout", ["reduceat", "columns"])
def test_a_generated_network_compiles_to_its_definition(layout):
    # Every activation, gated wta groups, a disabled behavior, back links: big enough for real columns.
    check_layout(random_network_data(600, 4000, seed=5, gated_share=0.4), layout)


@pytest.mark.parametrize("m, bound", [(1, 1), (50, 3), (5000, 7), (20000, 3000), (40, 10**7)])
def test_stable_order_is_the_stable_argsort(m, bound):
    # (40, 10**7): a bound far above the keys' count takes the packed sort instead of counting.
    key = np.random.default_rng(m).integers(0, bound, m)
    for dtype in (np.int64, np.int32):
        order = stable_order(key.astype(dtype), bound)
        assert order.dtype == np.intp and np.array_equal(order, np.argsort(key, kind="stable"))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_compiled_columns_layout_puts_link_k_of_the_target_of_rank_r_at_offset_k_plus_r(seed):
    rng = np.random.default_rng(seed)
    target = rng.integers(0, 300, 5000)
    by_target = stable_order(target, 300)
    plan, layout = plan_by_target(np.add, by_target, target, 0, "columns")
    tgt_sorted = target[by_target]
    first = np.flatnonzero(np.r_[True, tgt_sorted[1:] != tgt_sorted[:-1]])
    degree = np.diff(np.r_[first, tgt_sorted.size])
    rank = np.empty_like(first)
    rank[stable_order(degree.max() - degree, degree.max() + 1)] = np.arange(first.size)
    offsets = np.array([start for start, _ in plan.columns])
    plain = np.empty_like(by_target)  # from its definition, one link at a time
    for f, d, r in zip(first.tolist(), degree.tolist(), rank.tolist(), strict=True):
        for k in range(d):
            plain[offsets[k] + r] = by_target[f + k]
    assert np.array_equal(column_layout(by_target, first, degree, rank, offsets), plain)
    assert np.array_equal(layout, plain)
