"""The compiled step: one numba kernel for the whole step, the numpy engine's arithmetic unit by unit.

One pass per step over the links grouped by target (CSR by target, file
order within a target): each compute unit ORs the tags of its forward links
(back links are stored as ``~source``), decides whether it updates (gating),
and only then reduces ``O_i * W_ij`` with its activation class and applies
its output function, both chosen by a code inside the loop. Units whose
result depends on other units of the same step (``wta`` members, the fusion
group under priority arbitration) are finished after the pass, serially.
Large networks split the pass into chunks of about equal links, run by
numba's threads (as many as cores).

``settle`` runs its steps inside one call: no Python work per step. In a
serial network under fusion, a step computes only the units that read a unit
whose output or tags changed in the step before or that were set as inputs
since (a settle of the paper network changes a few dozen of its units a
step); every other unit keeps its state, which is what computing it would
give. What changed is kept from call to call; a write to the state from
outside the kernel makes the next step compute every unit (``forget``).
Compiled with ``cache=True``: the first use on a machine compiles (see the
README for the time); later processes load the cached machine code.
"""

# ruff: noqa: E741 (A, O and T are the spec's names for activations, outputs and tags)
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

# Unit kinds in the kernel.
_INPUT, _PLAIN, _DEFERRED = 0, 1, 2
# Activation classes (wta scores are sums).
_ACT = {"sum": 0, "product": 1, "max": 2, "min": 3, "wta": 0}
# Output functions; piecewise in np.interp's arithmetic (5) or the overflow-safe form (6), as the numpy engine.
_FN = {"identity": 0, "linear": 1, "threshold": 2, "tanh": 3, "relu": 4, "piecewise": 5}
_INTERP_SAFE_Y = 1e150
# From this many links the pass runs on numba's threads (below, waking them costs more than they save;
# measured on 2 shared cores: 100,000 links ran as fast on one thread).
PARALLEL_LINKS = 200_000
# Up to this many links a step computes only what its sources changed (sparse steps): the vehicle's network
# (363 links) settles in about half the time; at 2,000 and 100,000 links (bench engine's random networks,
# half their units tagged) the lists cost more than they save, and every unit is computed.
SPARSE_LINKS = 1_000
_CHUNKS_PER_THREAD = 4


@njit(cache=True, inline="always")
def _clip(v):
    return -1.0 if v < -1.0 else 1.0 if v > 1.0 else v


# What the pass leaves in ``todo`` per unit: its output still to compute, or (deferred units) its decision.
_DONE, _OUTPUT, _DEFER_UPDATE, _DEFER_KEEP = 0, 1, 2, 3


@njit(cache=True)
def _scalar_output(f, a, p0, p1, p2):
    """Output functions 0-4 of ``a`` (clipped): scalars only, so that numba inlines it."""
    if f == 0:
        y = a
    elif f == 1:
        y = a * p0 + p1
    elif f == 2:
        y = p1 if a >= p0 else p2
    elif f == 3:
        y = math.tanh(p0 * a)
    else:
        y = a if a > 0.0 else 0.0
    return _clip(y)


@njit(cache=True)
def _outputs(lo, hi, units, todo, nA, nO, fn, par, pw_ptr, pw_x, pw_y):
    """``nO = clip(f_O(nA))`` for the units ``units[lo:hi]`` marked ``_OUTPUT``. One loop over many
    units, not a call per unit: a call that takes arrays costs numba a reference count on each,
    more than the function itself."""
    for q in range(lo, hi):
        j = units[q]
        if todo[j] != _OUTPUT:
            continue
        todo[j] = _DONE
        a = nA[j]
        f = fn[j]
        if f < 5:
            nO[j] = _scalar_output(f, a, par[j, 0], par[j, 1], par[j, 2])
            continue
        # piecewise: segment k with x_k <= a < x_k+1, clamped to the last segment
        first, last = pw_ptr[j], pw_ptr[j + 1] - 1
        k = first
        while k < last - 1 and a >= pw_x[k + 1]:
            k += 1
        x0, x1, y0, y1 = pw_x[k], pw_x[k + 1], pw_y[k], pw_y[k + 1]
        if f == 5:  # np.interp's arithmetic, constant beyond the ends
            if a <= pw_x[first]:
                y = pw_y[first]
            elif a >= pw_x[last]:
                y = pw_y[last]
            elif a == x0:
                y = y0
            else:
                y = (y1 - y0) / (x1 - x0) * (a - x0) + y0
        else:  # the form that cannot overflow to inf - inf
            t = (a - x0) / (x1 - x0)
            t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
            y = (1.0 - t) * y0 + t * y1
        nO[j] = _clip(y)


@njit(cache=True)
def _note_update(j, step, O, in_ptr, in_src, gslot, uptr, gated_at, used):
    """Gated unit ``j`` updates in step ``step``: the step, and per link into it the output it reads."""
    gated_at[gslot[j]] = step
    k0 = in_ptr[j]
    u0 = uptr[j]
    for k in range(k0, in_ptr[j + 1]):
        used[u0 + k - k0] = O[in_src[k]]


@njit(cache=True)
def _units(units, lo, hi, tags_live, A, O, T, nA, nO, nT, todo, kind, act, fn, gated, gate, in_ptr, in_src, in_w,
           fwd_ptr, fwd_src, par, rec):
    """Units ``units[lo:hi]`` of one step (piecewise outputs left in ``todo``); returns how many of the plain ones
    emit a tag. ``rec``: what the step notes for explaining it (``_Record``)."""
    words = T.shape[0]
    emitting = 0
    for q in range(lo, hi):
        j = units[q]
        kd = kind[j]
        if kd == _INPUT:
            nA[j] = A[j]
            nO[j] = O[j]
            for w in range(words):
                nT[w, j] = 0
            continue
        # In_j: the OR of the tags on its forward links (in any order: OR does not care).
        live = False
        if tags_live:
            f0, f1 = fwd_ptr[j], fwd_ptr[j + 1]
            for w in range(words):
                r = np.uint64(0)
                for k in range(f0, f1):
                    r |= T[w, fwd_src[k]]
                nT[w, j] = r
                rec.arrived[w, j] |= r
                live = live or r != 0
        else:
            for w in range(words):
                nT[w, j] = 0
        update = True
        if gated[j]:
            update = False
            if live:
                for w in range(words):
                    if nT[w, j] & gate[w, j]:
                        update = True
        if kd == _PLAIN and not update:
            nA[j] = A[j]
            nO[j] = O[j]
            for w in range(words):
                nT[w, j] = 0
            continue
        if kd == _PLAIN and gated[j]:
            _note_update(j, rec.step, O, in_ptr, in_src, rec.gslot, rec.uptr, rec.gated_at, rec.used)
        # The activation over O_i * W_ij in file order, one loop per class.
        k0, k1 = in_ptr[j], in_ptr[j + 1]
        a = 0.0
        if k1 > k0:
            a = O[in_src[k0]] * in_w[k0]
            c = act[j]
            if c == 0:
                for k in range(k0 + 1, k1):
                    a += O[in_src[k]] * in_w[k]
            elif c == 1:
                for k in range(k0 + 1, k1):
                    a *= O[in_src[k]] * in_w[k]
            elif c == 2:
                for k in range(k0 + 1, k1):
                    x = O[in_src[k]] * in_w[k]
                    a = x if x > a else a
            else:
                for k in range(k0 + 1, k1):
                    x = O[in_src[k]] * in_w[k]
                    a = x if x < a else a
        if kd == _DEFERRED:  # finished after the pass (and counted there): keep the raw score and the decision
            nA[j] = a
            todo[j] = _DEFER_UPDATE if update else _DEFER_KEEP
            continue
        if live:
            emitting += 1
        a = _clip(a)
        nA[j] = a
        f = fn[j]
        if f < 5:
            nO[j] = _scalar_output(f, a, par[j, 0], par[j, 1], par[j, 2])
        else:
            todo[j] = _OUTPUT
    return emitting


@njit(cache=True, parallel=True)
def _units_parallel(chunks, units, tags_live, A, O, T, nA, nO, nT, todo, kind, act, fn, gated, gate, in_ptr, in_src,
                    in_w, fwd_ptr, fwd_src, par, pw_units, pw_ptr, pw_x, pw_y, rec):
    emitting = 0
    for c in prange(chunks.size - 1):
        lo, hi = chunks[c], chunks[c + 1]
        emitting += _units(units, lo, hi, tags_live, A, O, T, nA, nO, nT, todo, kind, act, fn, gated, gate, in_ptr,
                           in_src, in_w, fwd_ptr, fwd_src, par, rec)
        q0, q1 = np.searchsorted(pw_units, lo), np.searchsorted(pw_units, hi)
        _outputs(q0, q1, pw_units, todo, nA, nO, fn, par, pw_ptr, pw_x, pw_y)
    return emitting


@njit(cache=True)
def _priority(O, nA, fusion, p_src, p_w, p_row, p_col, best_above, center_below, enabled, center):
    """The fusion group's activations under priority arbitration (engine._priority_command, from own outputs)."""
    rows, cols = best_above.size, fusion.size
    prefs = np.zeros((rows, cols))
    for k in range(p_src.size):
        prefs[p_row[k], p_col[k]] += O[p_src[k]] * p_w[k]
    winner = -1
    for r in range(rows):
        best = prefs[r, 0]
        for q in range(1, cols):
            best = prefs[r, q] if prefs[r, q] > best else best
        if enabled[r] and (best > best_above[r] or prefs[r, center] < center_below[r]):
            winner = r
            break
    if winner < 0:
        for r in range(rows - 1, -1, -1):
            if enabled[r]:
                winner = r
                break
    for q in range(cols):
        nA[fusion[q]] = 0.0
    if winner >= 0:
        q_best = 0
        for q in range(1, cols):
            if prefs[winner, q] > prefs[winner, q_best]:
                q_best = q
        nA[fusion[q_best]] = 1.0


@njit(cache=True)
def _finish_group(g, A, O, nA, nO, nT, todo, wta_ptr, wta_units, in_ptr, in_src, gated, rec):
    """wta group ``g`` after the pass (its members' outputs left in ``todo``); returns how many of them emit.
    Its members pass on, and are noted to have received, the union of what they received."""
    words = nT.shape[0]
    g0, g1 = wta_ptr[g], wta_ptr[g + 1]
    update = False
    for m in range(g0, g1):
        update = update or todo[wta_units[m]] == _DEFER_UPDATE
    live = False
    for w in range(words):
        union = np.uint64(0)
        for m in range(g0, g1):
            union |= nT[w, wta_units[m]]
        for m in range(g0, g1):
            nT[w, wta_units[m]] = union
            rec.arrived[w, wta_units[m]] |= union
        live = live or union != 0
    if update:  # ties go to the lowest group index
        win = wta_units[g0]
        for m in range(g0 + 1, g1):
            if nA[wta_units[m]] > nA[win]:
                win = wta_units[m]
        for m in range(g0, g1):
            j = wta_units[m]
            nA[j] = 1.0 if j == win else 0.0
            todo[j] = _OUTPUT
            if gated[j]:
                _note_update(j, rec.step, O, in_ptr, in_src, rec.gslot, rec.uptr, rec.gated_at, rec.used)
        if live:
            return g1 - g0
    else:
        for m in range(g0, g1):
            j = wta_units[m]
            nA[j] = A[j]
            nO[j] = O[j]
            todo[j] = _DONE
            for w in range(words):
                nT[w, j] = 0
    return 0


@njit(cache=True)
def _finish(A, O, nA, nO, nT, todo, fn, par, pw_ptr, pw_x, pw_y, wta_ptr, wta_units, rest,
            fusion, p_src, p_w, p_row, p_col, best_above, center_below, enabled, center, in_ptr, in_src, gated, rec):
    """Priority arbitration, then wta groups, then the other deferred units; returns how many emit."""
    words = nT.shape[0]
    if fusion.size:
        _priority(O, nA, fusion, p_src, p_w, p_row, p_col, best_above, center_below, enabled, center)
    emitting = 0
    for g in range(wta_ptr.size - 1):
        emitting += _finish_group(g, A, O, nA, nO, nT, todo, wta_ptr, wta_units, in_ptr, in_src, gated, rec)
    for j in rest:
        if todo[j] == _DEFER_UPDATE:
            nA[j] = _clip(nA[j])
            todo[j] = _OUTPUT
            if gated[j]:
                _note_update(j, rec.step, O, in_ptr, in_src, rec.gslot, rec.uptr, rec.gated_at, rec.used)
            live = False
            for w in range(words):
                live = live or nT[w, j] != 0
            if live:
                emitting += 1
        else:
            nA[j] = A[j]
            nO[j] = O[j]
            todo[j] = _DONE
            for w in range(words):
                nT[w, j] = 0
    _outputs(0, wta_units.size, wta_units, todo, nA, nO, fn, par, pw_ptr, pw_x, pw_y)
    _outputs(0, rest.size, rest, todo, nA, nO, fn, par, pw_ptr, pw_x, pw_y)
    return emitting


@njit(cache=True, inline="always")
def _differs(x, y):
    """Whether two floats differ in their bits (a NaN always differs; so do 0.0 and -0.0)."""
    return x != y or (x == 0.0 and math.copysign(1.0, x) != math.copysign(1.0, y))


# The sparse steps' scratch (``work``, int64) in regions of n: flags and lists. To compute: flags, list; moved (the
# state differs from the spares'): flags, list; the units being computed; wta groups to finish (flags); changed
# in what others read (output, tags): flags, list. Then whether the lists hold and the three lists' lengths.
_TODO_F, _MOVED_F, _TODO_L, _MOVED_L, _DOING, _GROUP_F, _CHANGED_F, _CHANGED_L, _VALID = range(9)
_SET_LISTS = ((_TODO_F, _TODO_L), (_MOVED_F, _MOVED_L), (_CHANGED_F, _CHANGED_L))  # their lengths: after _VALID


class KernelState(NamedTuple):
    """One engine's arrays, as ``_state`` cuts them from its four buffers (``KernelNetwork.buffers``: numba unboxes
    each array of a call, about 70-100 ns each, so a call takes four, not thirteen): the state ``A, O, T``, the
    spares ``nA, nO, nT`` that a step is computed into (after an odd number of steps the state is in the spares:
    ``half`` says which), what is left to do per unit (``todo``), the sparse steps' lists (``work``), then what the
    steps note and hold (``_Record``).

    The buffers: floats ``[A0 O0 A1 O1 | used | clamp values]``, words ``[T0, T1, arrived]`` (3, words, n), ints
    ``[work | gated_at | clamp count, clamped units]``."""

    A: np.ndarray
    O: np.ndarray
    T: np.ndarray
    nA: np.ndarray
    nO: np.ndarray
    nT: np.ndarray
    todo: np.ndarray
    work: np.ndarray
    gated_at: np.ndarray
    used: np.ndarray
    arrived: np.ndarray
    clamp_idx: np.ndarray
    clamp_val: np.ndarray


class _Record(NamedTuple):
    """What a step notes for explaining it, and the clamps it holds: the step's number (the engine's ``steps``
    after it); per gated unit the step of its last update (``gated_at``, by ``gslot``) and, per link into it
    (from ``uptr``, links by target in file order), the output that update read (``used``); per unit the tags
    that arrived (ORed in); the clamped units and their values."""

    step: int
    gslot: np.ndarray
    uptr: np.ndarray
    gated_at: np.ndarray
    used: np.ndarray
    arrived: np.ndarray
    clamp_idx: np.ndarray
    clamp_val: np.ndarray


class KernelLayout(NamedTuple):
    """A network laid out for ``run_steps`` (``KernelNetwork``): the arrays of ``_Net`` in four packs by type, in
    ``_Net``'s order (numba unboxes each array of a call: 31 arrays would cost more than a step of the vehicle's
    network), and the gate masks (2-D). ``ints`` begins with a header (``_HEAD``): the priority arbitration's
    center choice, whether steps are sparse, how many units are gated and how many links go into them, then
    ``at[2k], at[2k + 1]``, where array k begins and ends in its pack."""

    ints: np.ndarray  # int64
    floats: np.ndarray  # float64
    codes: np.ndarray  # uint8
    srcs: np.ndarray  # uint32: numba checks no negative index
    gate: np.ndarray


class _Net(NamedTuple):
    """``KernelLayout`` cut into its arrays inside the kernel (``_network``); the packs hold them in this order."""

    chunks: np.ndarray  # ints
    units: np.ndarray
    in_ptr: np.ndarray
    fwd_ptr: np.ndarray
    pw_units: np.ndarray
    pw_ptr: np.ndarray
    wta_ptr: np.ndarray
    wta_units: np.ndarray
    rest: np.ndarray
    group_of: np.ndarray
    out_ptr: np.ndarray
    out_tgt: np.ndarray
    fusion: np.ndarray
    p_src: np.ndarray
    p_row: np.ndarray
    p_col: np.ndarray
    gslot: np.ndarray
    uptr: np.ndarray
    in_w: np.ndarray  # floats
    pw_x: np.ndarray
    pw_y: np.ndarray
    p_w: np.ndarray
    best_above: np.ndarray
    center_below: np.ndarray
    kind: np.ndarray  # codes
    act: np.ndarray
    fn: np.ndarray
    gated: np.ndarray
    enabled: np.ndarray
    in_src: np.ndarray  # srcs
    fwd_src: np.ndarray
    par: np.ndarray  # floats, (units, 3) as cut
    gate: np.ndarray
    center: int


# Which pack each of _Net's arrays is in (gate comes from KernelLayout's own field), and the ints' header.
_PACKS = (("ints", np.int64, _Net._fields[:18]), ("floats", np.float64, (*_Net._fields[18:24], "par")),
          ("codes", np.uint8, _Net._fields[24:29]), ("srcs", np.uint32, _Net._fields[29:31]))
_CENTER, _SPARSE, _GATED, _USED, _HEAD = range(5)


@njit(cache=True, inline="always")
def _cut(pack, ints, k):
    return pack[ints[_HEAD + 2 * k]:ints[_HEAD + 2 * k + 1]]


@njit(cache=True, inline="always")
def _network(lay):
    i, f, c, s = lay.ints, lay.floats, lay.codes, lay.srcs
    kind = _cut(c, i, 25)
    return _Net(_cut(i, i, 0), _cut(i, i, 1), _cut(i, i, 2), _cut(i, i, 3), _cut(i, i, 4), _cut(i, i, 5),
                _cut(i, i, 6), _cut(i, i, 7), _cut(i, i, 8), _cut(i, i, 9), _cut(i, i, 10), _cut(i, i, 11),
                _cut(i, i, 12), _cut(i, i, 13), _cut(i, i, 14), _cut(i, i, 15), _cut(i, i, 16),
                _cut(i, i, 17), _cut(f, i, 18), _cut(f, i, 19), _cut(f, i, 20), _cut(f, i, 21),
                _cut(f, i, 22), _cut(f, i, 23), kind, _cut(c, i, 26), _cut(c, i, 27),
                _cut(c, i, 28), _cut(c, i, 29), _cut(s, i, 30), _cut(s, i, 31),
                _cut(f, i, 24).reshape((kind.size, 3)), lay.gate, i[_CENTER])


@njit(cache=True, inline="always")
def _state(half, F, W, I, todo, ints):
    """An engine's four buffers cut into its arrays (``KernelState``)."""
    n, g, u = todo.size, ints[_GATED], ints[_USED]
    now, spare = 2 * n * half, 2 * n * (1 - half)
    w0 = _VALID * n + 4
    m = I[w0 + g]
    return KernelState(F[now:now + n], F[now + n:now + 2 * n], W[half], F[spare:spare + n],
                       F[spare + n:spare + 2 * n], W[1 - half], todo, I[:w0], I[w0:w0 + g], F[4 * n:4 * n + u],
                       W[2], I[w0 + g + 1:w0 + g + 1 + m], F[4 * n + u:4 * n + u + m])


@njit(cache=True)
def _full_step(net, live, sA, sO, sT, dA, dO, dT, todo, rec):
    """One step computing every unit, from ``sA, sO, sT`` into ``dA, dO, dT``; returns how many units emit."""
    if net.chunks.size > 2:
        live = _units_parallel(net.chunks, net.units, live > 0, sA, sO, sT, dA, dO, dT, todo, net.kind, net.act,
                               net.fn, net.gated, net.gate, net.in_ptr, net.in_src, net.in_w, net.fwd_ptr,
                               net.fwd_src, net.par, net.pw_units, net.pw_ptr, net.pw_x, net.pw_y, rec)
    else:
        live = _units(net.units, 0, net.kind.size, live > 0, sA, sO, sT, dA, dO, dT, todo, net.kind, net.act,
                      net.fn, net.gated, net.gate, net.in_ptr, net.in_src, net.in_w, net.fwd_ptr, net.fwd_src,
                      net.par, rec)
        _outputs(0, net.pw_units.size, net.pw_units, todo, dA, dO, net.fn, net.par, net.pw_ptr, net.pw_x, net.pw_y)
    return live + _finish(sA, sO, dA, dO, dT, todo, net.fn, net.par, net.pw_ptr, net.pw_x, net.pw_y, net.wta_ptr,
                          net.wta_units, net.rest, net.fusion, net.p_src, net.p_w, net.p_row, net.p_col,
                          net.best_above, net.center_below, net.enabled, net.center, net.in_ptr, net.in_src,
                          net.gated, rec)


@njit(cache=True)
def _hold(dA, dO, clamp_idx, clamp_val):
    """Clamped units at their values, whatever the step computed."""
    for q in range(clamp_idx.size):
        dA[clamp_idx[q]] = clamp_val[q]
        dO[clamp_idx[q]] = clamp_val[q]


@njit(cache=True)
def run_steps(steps, until_quiet, live, done, half, F, W, I, todo, layout):  # long: split, 0.3 us more a step
    """Up to ``steps`` steps (with ``until_quiet``: stop once no unit emits a tag) of the network ``layout`` (a
    ``KernelLayout``'s fields as a plain tuple: numba types a NamedTuple argument in Python, about 1.5 us a call;
    named again here) from an engine's buffers (``KernelState``, the state in ``half``). ``live``: how many units
    emit a tag, exactly; ``done``: the steps run before (the first step is number ``done + 1``). Returns (steps,
    emitting).

    With ``layout.sparse`` (serial networks without priority arbitration), a step computes only the units that
    read a unit whose output or tags changed in the step before (or that ``set_inputs`` set since), when
    ``state.work`` holds those lists (after a step of this kernel, with nothing written since but by
    ``set_inputs``); otherwise every unit. Every other unit's new state is its present one, which is what
    computing it would give: a unit's new state depends only on its sources' outputs and tags and on its own
    state, and none of them changed. A wta group is computed as one. The readers of a unit that emits are
    computed too (they receive its tags again: a gated one updates again, as the numpy engine notes)."""
    layout = KernelLayout(*layout)
    state = _state(half, F, W, I, todo, layout.ints)
    net = _network(layout)
    work = state.work
    sparse = layout.ints[_SPARSE] == 1
    n, words = net.kind.size, state.T.shape[0]
    tail = _VALID * n
    listed = sparse and work[tail] == 1
    nd, nm, nc = work[tail + 1], work[tail + 2], work[tail + 3]
    k = 0
    while k < steps and (live > 0 or not until_quiet):
        sA, sO, sT = (state.A, state.O, state.T) if k % 2 == 0 else (state.nA, state.nO, state.nT)
        dA, dO, dT = (state.nA, state.nO, state.nT) if k % 2 == 0 else (state.A, state.O, state.T)
        todo = state.todo
        rec = _Record(done + k + 1, net.gslot, net.uptr, state.gated_at, state.used, state.arrived, state.clamp_idx,
                      state.clamp_val)
        if listed:
            # The readers of what changed are computed, and with a wta member its whole group.
            for q in range(nc):
                j = work[_CHANGED_L * n + q]
                work[_CHANGED_F * n + j] = 0
                for r in range(net.out_ptr[j], net.out_ptr[j + 1]):
                    t = net.out_tgt[r]
                    if work[_TODO_F * n + t] == 0:  # (written out: a call that takes an array costs more)
                        work[_TODO_F * n + t] = 1
                        work[_TODO_L * n + nd] = t
                        nd += 1
            count = 0
            for q in range(nd):
                j = work[_TODO_L * n + q]
                work[_DOING * n + count] = j
                count += 1
                g = net.group_of[j]
                if g >= 0 and work[_GROUP_F * n + g] == 0:
                    work[_GROUP_F * n + g] = 1
                    for m in range(net.wta_ptr[g], net.wta_ptr[g + 1]):
                        u = net.wta_units[m]
                        if work[_TODO_F * n + u] == 0:
                            work[_TODO_F * n + u] = 1
                            work[_DOING * n + count] = u
                            count += 1
            # A unit that moved in the step before and is not computed now: its present state into the spares.
            for q in range(nm):
                j = work[_MOVED_L * n + q]
                work[_MOVED_F * n + j] = 0
                if work[_TODO_F * n + j] == 0:
                    dA[j] = sA[j]
                    dO[j] = sO[j]
                    for w in range(words):
                        dT[w, j] = sT[w, j]
            for q in range(count):
                work[_TODO_F * n + work[_DOING * n + q]] = 0
            lo = _DOING * n
            _units(work, lo, lo + count, True, sA, sO, sT, dA, dO, dT, todo, net.kind, net.act, net.fn, net.gated,
                   net.gate, net.in_ptr, net.in_src, net.in_w, net.fwd_ptr, net.fwd_src, net.par, rec)
            _outputs(lo, lo + count, work, todo, dA, dO, net.fn, net.par, net.pw_ptr, net.pw_x, net.pw_y)
            for g in range(net.wta_ptr.size - 1):
                if work[_GROUP_F * n + g]:
                    work[_GROUP_F * n + g] = 0
                    _finish_group(g, sA, sO, dA, dO, dT, todo, net.wta_ptr, net.wta_units, net.in_ptr, net.in_src,
                                  net.gated, rec)
                    _outputs(net.wta_ptr[g], net.wta_ptr[g + 1], net.wta_units, todo, dA, dO, net.fn, net.par,
                             net.pw_ptr, net.pw_x, net.pw_y)
        else:
            live = _full_step(net, live, sA, sO, sT, dA, dO, dT, todo, rec)
            count = n
            if sparse:
                work[:tail] = 0
        _hold(dA, dO, state.clamp_idx, state.clamp_val)
        if sparse:  # what moved and what changed in this step, and (sparse) who emits now
            nd, nm, nc = 0, 0, 0
            change = 0
            for q in range(count):
                j = work[_DOING * n + q] if listed else q
                read_changed = False
                was, now = False, False
                for w in range(words):
                    read_changed = read_changed or dT[w, j] != sT[w, j]
                    was = was or sT[w, j] != 0
                    now = now or dT[w, j] != 0
                change += (1 if now else 0) - (1 if was else 0)
                read_changed = read_changed or _differs(dO[j], sO[j])
                if read_changed or _differs(dA[j], sA[j]):  # (each unit is here once: no flag to test)
                    work[_MOVED_F * n + j] = 1
                    work[_MOVED_L * n + nm] = j
                    nm += 1
                if read_changed or now:
                    work[_CHANGED_F * n + j] = 1
                    work[_CHANGED_L * n + nc] = j
                    nc += 1
            if listed:
                live += change
            listed = True
        k += 1
    if listed:
        work[tail], work[tail + 1], work[tail + 2], work[tail + 3] = 1, nd, nm, nc
    return k, live


@njit(cache=True)
def set_inputs(idx, values, half, F, W, I, tags):
    """``Engine.set_input_array`` in one call, on an engine's buffers (``KernelState``, the state in ``half``):
    input ``idx[k]`` takes ``values[k]`` clipped to [-1, 1] as its activation and output, and emits its tag
    alone (``tags``: each unit's tag's word and bit, ``KernelNetwork.input_tags``). Returns (how many values were
    clipped, the change in the number of units emitting), or (``-1 - k``, 0) for the first value ``k`` that is
    not finite (then nothing is set). While ``work`` holds the sparse steps' lists (``run_steps``), each input set is
    listed as moved, changed and to compute."""
    for k in range(idx.size):
        if not np.isfinite(values[k]):
            return -1 - k, 0
    n = tags.shape[1]
    at = 2 * n * half
    A, O, T, work = F[at:at + n], F[at + n:at + 2 * n], W[half], I[:_VALID * n + 4]
    tag_word, tag_bit = tags[0], tags[1]
    tail = _VALID * n
    listing = work[tail] == 1
    clipped, live = 0, 0
    for k in range(idx.size):
        v = values[k]
        a = _clip(v)
        if a != v:
            clipped += 1
        i = idx[k]
        A[i] = a
        O[i] = a
        was = False
        for w in range(T.shape[0]):
            was = was or T[w, i] != 0
            T[w, i] = 0
        T[tag_word[i], i] = tag_bit[i]
        live += (1 if T[tag_word[i], i] != 0 else 0) - (1 if was else 0)
        if listing:
            for r in range(3):  # to compute, moved, changed: an input set twice is listed once
                flags, lst = _SET_LISTS[r]
                if work[flags * n + i] == 0:
                    work[flags * n + i] = 1
                    c = work[tail + 1 + r]
                    work[lst * n + c] = i
                    work[tail + 1 + r] = c + 1
    return clipped, live


@njit(cache=True)
def back_link_search(inputs, node, ptr, out_links, target_node):
    """The spec's depth-first search for back links, from each unvisited input root in turn (``compile.find_back_links``
    lays out its arrays: ``out_links`` each node's outgoing links in search order, ``target_node`` their target's node).
    Returns which of ``out_links`` are back links."""
    n = node.size
    back = np.zeros(out_links.size, dtype=np.bool_)
    visited = np.zeros(n, dtype=np.bool_)
    on_path = np.zeros(n, dtype=np.bool_)
    pos = ptr[:-1].copy()
    stack = np.empty(n, dtype=np.int64)
    for r in inputs:
        root = node[r]
        if visited[root]:
            continue
        visited[root] = on_path[root] = True
        stack[0] = root
        depth = 1
        while depth:
            u = stack[depth - 1]
            if pos[u] == ptr[u + 1]:
                on_path[u] = False
                depth -= 1
                continue
            link = out_links[pos[u]]
            pos[u] += 1
            v = target_node[link]
            if on_path[v]:
                back[link] = True
            elif not visited[v]:
                visited[v] = on_path[v] = True
                stack[depth] = v
                depth += 1
    return back


class KernelNetwork:
    """A compiled network laid out for the kernel (built from the numpy engine's arrays)."""

    def __init__(self, c, threads: int | None = None, parallel_links: int = PARALLEL_LINKS, sparse: bool = True,
                 sparse_links: int = SPARSE_LINKS):
        """``threads``: how many threads share a step (default: numba's, the cores present); the pass
        runs on them when the network has at least ``parallel_links`` links. ``sparse``: a step computes
        only the units whose sources changed (``run_steps``; serial networks under fusion with at most
        ``sparse_links`` links)."""
        n = c.n_units
        self._links(c)
        self._output_functions(c)
        self._deferred(c)
        self.gated = np.zeros(n, dtype=np.bool_)
        self.gated[c.gated_units] = True
        self.gate = np.zeros((c.n_words, n), dtype=np.uint64)
        self.gate[:, c.gated_units] = c.gate_of_gated
        # Where a gated unit's last update is noted: its slot among the gated units, its links' first place.
        self.gslot = np.full(n, -1, dtype=np.int64)
        self.gslot[c.gated_units] = np.arange(c.gated_units.size)
        degree = np.where(self.gated, np.diff(self.in_ptr), 0)
        self.uptr = np.r_[0, np.cumsum(degree)[:-1]].astype(np.int64) if n else np.zeros(0, np.int64)
        self.chunks = self._chunks(numba.get_num_threads() if threads is None else threads, parallel_links)
        self.units = np.arange(n, dtype=np.int64)  # the full pass's units, in order
        # For the sparse steps: each unit's wta group (-1: none), and who reads each unit (its links by source).
        self.group_of = np.full(n, -1, dtype=np.int64)
        self.group_of[self.wta_units] = np.repeat(np.arange(self.wta_ptr.size - 1), np.diff(self.wta_ptr))
        by_source = np.argsort(self.in_src, kind="stable")
        self.out_ptr = np.searchsorted(self.in_src[by_source], np.arange(n + 1)).astype(np.int64)
        self.out_tgt = np.repeat(np.arange(n, dtype=np.int64), np.diff(self.in_ptr))[by_source]
        self._sparse = bool(sparse and int(self.in_ptr[-1]) <= sparse_links and not self.parallel
                            and not self.fusion.size and not self.rest.size)
        # Each unit's tag (an input's): its word and bit, for ``set_inputs``.
        tag = np.maximum(c.input_tag, 0)
        self.input_tags = np.array([tag // 64, np.left_shift(np.uint64(1), (tag % 64).astype(np.uint64))],
                                   dtype=np.uint64)
        self.layout = self._pack()
        self.plain_layout = tuple(self.layout)  # what run_steps takes

    def _links(self, c) -> None:
        """Every link by target (file order within), and the forward links by target, for the tag pass."""
        n = c.n_units
        order = np.argsort(c.link_target, kind="stable")
        tgt = c.link_target[order]
        self.in_ptr = np.searchsorted(tgt, np.arange(n + 1)).astype(np.int64)
        self.in_src = c.link_source[order].astype(np.uint32)  # unsigned: numba checks no negative index
        self.in_w = np.where(c.disabled[c.link_source], 0.0, c.link_weight)[order]
        fwd = order[~c.back_link[order]]
        self.fwd_ptr = np.searchsorted(c.link_target[fwd], np.arange(n + 1)).astype(np.int64)
        self.fwd_src = c.link_source[fwd].astype(np.uint32)

    def _output_functions(self, c) -> None:
        """Each compute unit's activation class, output function and parameters; piecewise curves end to end."""
        n = c.n_units
        act = np.zeros(n, dtype=np.uint8)
        fn = np.zeros(n, dtype=np.uint8)
        par = np.zeros((n, 3))
        curves: list[tuple[int, list]] = []
        for i, u in enumerate(c.network.units):
            if u.is_input:
                continue
            act[i] = _ACT[u.activation_fn]
            out = u.output_fn
            fn[i] = _FN[out.fn]
            if out.fn == "linear":
                par[i, :2] = out.gain, out.bias
            elif out.fn == "threshold":
                par[i] = out.theta, out.high, out.low
            elif out.fn == "tanh":
                par[i, 0] = out.gain
            elif out.fn == "piecewise":
                curves.append((i, out.points))
        counts = np.zeros(n, dtype=np.int64)
        for i, pts in curves:
            counts[i] = len(pts)
        self.pw_ptr = np.r_[0, np.cumsum(counts)].astype(np.int64)
        pts = [p for _, ps in curves for p in ps]
        self.pw_x = np.array([p[0] for p in pts], dtype=float)
        self.pw_y = np.array([p[1] for p in pts], dtype=float)
        if np.any(np.abs(self.pw_y) >= _INTERP_SAFE_Y):  # as the numpy engine: one form for every curve
            fn[fn == _FN["piecewise"]] = 6
        self.act, self.fn, self.par = act, fn, par
        self.pw_units = np.flatnonzero(fn >= _FN["piecewise"]).astype(np.int64)

    def _deferred(self, c) -> None:
        """The units finished after the pass (wta groups, the fusion group under priority arbitration) and the
        priority arbitration's arrays (empty under fusion)."""
        n = c.n_units
        kind = np.where(c.is_input, _INPUT, _PLAIN).astype(np.uint8)
        g = c.wta
        self.wta_units = g.units.astype(np.int64) if g is not None else np.zeros(0, np.int64)
        self.wta_ptr = (np.r_[g.starts, g.units.size] if g is not None else np.zeros(1)).astype(np.int64)
        p = c.priority
        self.fusion = p.fusion_units.astype(np.int64) if p is not None else np.zeros(0, np.int64)
        kind[self.wta_units] = _DEFERRED
        kind[self.fusion] = _DEFERRED
        is_wta = np.zeros(n, dtype=bool)
        is_wta[self.wta_units] = True
        self.rest = np.flatnonzero((kind == _DEFERRED) & ~is_wta).astype(np.int64)
        self.kind = kind
        none, nothing = np.zeros(0, np.int64), np.zeros(0)
        self.p_src: np.ndarray = none if p is None else p.link_source  # each link into the fusion group
        self.p_row: np.ndarray = none if p is None else p.link_row
        self.p_col: np.ndarray = none if p is None else p.link_col
        self.p_w: np.ndarray = nothing if p is None else p.link_weight
        self.best_above: np.ndarray = nothing if p is None else p.best_above  # each behavior's rule
        self.center_below: np.ndarray = nothing if p is None else p.center_below
        self.enabled: np.ndarray = np.zeros(0, np.bool_) if p is None else p.enabled.astype(np.bool_)
        self.center = 0 if p is None else int(p.center)

    def _pack(self) -> KernelLayout:
        """``run_steps``'s network, gathered once (it runs every control tick): ``_Net``'s arrays in four packs
        by type, the ints after their header."""
        arrays = {name: getattr(self, name).ravel() for _, _, names in _PACKS for name in names}
        arrays["gated"], arrays["enabled"] = self.gated.view(np.uint8), self.enabled.view(np.uint8)
        head = [self.center, int(self._sparse), int((self.gslot >= 0).sum()),
                int(np.diff(self.in_ptr)[self.gated].sum())]
        at: list[int] = []
        for _, _, names in _PACKS:
            ends = np.cumsum([0] + [arrays[name].size for name in names])
            at += [x for lo, hi in zip(ends[:-1], ends[1:], strict=True) for x in (lo, hi)]
        at = [x + _HEAD + len(at) if k < 2 * len(_PACKS[0][2]) else x for k, x in enumerate(at)]
        packs = {pack: np.concatenate([arrays[name] for name in names]).astype(dtype)
                 for pack, dtype, names in _PACKS}
        packs["ints"] = np.r_[np.array(head + at, dtype=np.int64), packs["ints"]]
        return KernelLayout(**packs, gate=self.gate)

    def _chunks(self, threads: int, parallel_links: int) -> np.ndarray:
        """Unit boundaries of about equal work (links + units) for the threads, or one chunk."""
        n = self.kind.size
        if threads < 2 or int(self.in_ptr[-1]) < parallel_links or n < 2:
            return np.array([0, n], dtype=np.int64)
        work = self.in_ptr + np.arange(n + 1)
        cuts = np.searchsorted(work, np.linspace(0, work[-1], threads * _CHUNKS_PER_THREAD + 1))
        return np.unique(np.r_[0, cuts[1:-1], n]).astype(np.int64)

    @property
    def sparse(self) -> bool:
        """Whether steps compute only what their sources changed (fixed at construction: packed into the layout)."""
        return self._sparse

    @property
    def parallel(self) -> bool:
        return self.chunks.size > 2

    def buffers(self, words: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A new engine's buffers (``KernelState``), zeros: floats, words, ints and ``todo``."""
        n, g, u = self.kind.size, int(self.layout.ints[_GATED]), int(self.layout.ints[_USED])
        return (np.zeros(5 * n + u), np.zeros((3, words, n), dtype=np.uint64),
                np.zeros(_VALID * n + 4 + g + 1 + n, dtype=np.int64), np.zeros(n, dtype=np.uint8))

    def views(self, half: int, F: np.ndarray, W: np.ndarray, I: np.ndarray) -> KernelState:
        """The arrays of an engine's buffers, the state in ``half`` (``todo`` and the clamps' views left empty: the
        engine keeps them)."""
        n, g, u = self.kind.size, int(self.layout.ints[_GATED]), int(self.layout.ints[_USED])
        now, spare, w0 = 2 * n * half, 2 * n * (1 - half), _VALID * n + 4
        none = np.zeros(0)
        return KernelState(F[now:now + n], F[now + n:now + 2 * n], W[half], F[spare:spare + n],
                           F[spare + n:spare + 2 * n], W[1 - half], none, I[:w0], I[w0:w0 + g], F[4 * n:4 * n + u],
                           W[2], none, none)

    def clamp_slots(self, F: np.ndarray, I: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """Where an engine's buffers hold its clamps: the units' slots, the values' slots, and the place of their
        count in ``I``."""
        n, g, u = self.kind.size, int(self.layout.ints[_GATED]), int(self.layout.ints[_USED])
        at = _VALID * n + 4 + g
        return I[at + 1:at + 1 + n], F[4 * n + u:5 * n + u], at

    @staticmethod
    def forget(work: np.ndarray) -> None:
        """The state was written outside the kernel: the next step computes every unit."""
        work[-4] = 0


@njit(cache=True)
def counting_order(key, bound):
    """segments.stable_order by counting (keys in ``[0, bound)``): where each position goes when the keys are
    sorted, equal keys in position order. O(keys + bound), no comparisons."""
    start = np.zeros(bound + 1, dtype=np.int64)
    for k in key:
        start[k + 1] += 1
    for b in range(bound):
        start[b + 1] += start[b]
    order = np.empty(key.size, dtype=np.intp)
    for i in range(key.size):
        k = key[i]
        order[start[k]] = i
        start[k] += 1
    return order


@njit(cache=True)
def column_layout(by_target, first, degree, rank, offsets):
    """segments.plan_by_target's columns layout in one pass: link k of the segment (target) of rank r goes to
    ``offsets[k] + r``."""
    layout = np.empty_like(by_target)
    for s in range(first.size):
        r = rank[s]
        f = first[s]
        for k in range(degree[s]):
            layout[offsets[k] + r] = by_target[f + k]
    return layout
