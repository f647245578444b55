"""The engine: one synchronous step of a compiled network, vectorized.

State per unit: activation ``A``, output ``O`` and the tags ``T`` it emits now
(a bitset, one uint64 word per 64 tags). A step computes the next state from
the current one only, as ``static/network-format.md`` defines it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from finegrain.model import Network
from finegrain.model.constants import ENGINE_BACKENDS

from .compile import CompiledNetwork, compile_network

_ZERO = np.uint64(0)
# Hot-path calls go to ufuncs and array methods directly: numpy's Python wrappers
# (np.clip, np.flatnonzero, np.repeat, ...) cost a few microseconds each, which is most
# of a step at a few hundred units. Clipping in place: the array method (at 191 units 3.5-3.7 us a
# call against 6-6.7 us for np.clip and 4.1-4.3 us for np.minimum(np.maximum(...)); numpy's private
# ufunc, 1.9-3.2 us, is not public API).
# Below this share of forward links carrying tags, tags are pushed from their emitters only.
_SPARSE_TAG_SHARE = 0.25
# Up to this many distinct tags in flight, the sparse push ORs one tag at a time (faster than ufunc.at).
_FEW_TAGS = 4
BACKENDS = ENGINE_BACKENDS


class EngineError(ValueError):
    """A request the engine refuses (an unknown unit, a non-input, a value that is not finite)."""


@dataclass(frozen=True)
class UnitState:
    """One unit's state by value. ``output`` is the unit's own output, before a disabled
    behavior holds what it sends at 0, so that switching a behavior back on restores it."""

    activation: float
    output: float
    tags: frozenset[str]


def _frozen(a: np.ndarray) -> np.ndarray:
    out = a.copy()
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class EngineState:
    """An engine's state as a value (read-only copies): per unit ``A``, ``O`` (its own output) and ``T`` (the tags
    it emits, a bitset per word), how many units emit, the steps run, the inputs
    clipped, what each unit's last update read (``prev_O``; for gated units the step of it, ``gated_at``, and
    per link the output it read, ``used``), the tags arrived since ``clear_arrivals``, the clamps and the
    clamped inputs' last streamed values. The compiled network is not in it: an engine of the same
    compilation restores it."""

    A: np.ndarray
    O: np.ndarray  # noqa: E741  (the format's own name for a unit's output, as A and T)
    T: np.ndarray
    live: int
    steps: int
    clipped_inputs: int
    prev_O: np.ndarray
    gated_at: np.ndarray
    used: np.ndarray
    arrived: np.ndarray
    clamp_idx: np.ndarray
    clamp_val: np.ndarray
    stream: tuple[tuple[int, float], ...]


# The backend of an Engine made without one (the CLI's --engine sets it, so that it reaches every
# engine of an episode, a sweep's worker processes and the server's runtime alike).
BACKEND_VARIABLE = "FINEGRAIN_ENGINE"


def resolve_backend(backend: str | None = None) -> str:
    """``"numpy"`` or ``"compiled"``: what ``backend`` (default: $FINEGRAIN_ENGINE, else ``"auto"``) runs here."""
    return "numpy" if _kernel_module(backend) is None else "compiled"


def _kernel_module(backend: str | None):
    """The compiled kernel's module for ``backend``, or None for the numpy engine."""
    if backend is None:
        backend = os.environ.get(BACKEND_VARIABLE) or "auto"
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, not {backend!r}")
    if backend == "numpy":
        return None
    try:
        from . import kernel
    except ImportError as exc:
        if backend == "compiled":
            raise EngineError(f"backend 'compiled' needs numba, which does not import here ({exc})") from None
        return None
    return kernel


def _finite(what: str, value: object) -> float:
    v = float(value) if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) \
        else math.nan
    if not math.isfinite(v):
        raise EngineError(f"{what}: expected a finite number, got {value!r}")
    return v


class Engine:
    """Steps one behavior network.

    Observes nothing by itself: inputs come through ``set_input``/``set_inputs``;
    ``step`` and ``settle`` advance it; ``activations``, ``outputs`` and
    ``tags`` read it out.
    """

    def __init__(self, network: Network | CompiledNetwork, state: Mapping[str, UnitState] | None = None,
                 tag_pass: str = "auto", arbitration: str = "fusion", backend: str | None = None):
        """``arbitration``: ``"fusion"`` or ``"priority"`` (when given a ``Network``; a
        ``CompiledNetwork`` carries its own). ``backend``: ``"compiled"`` (the numba kernel,
        kernel.py), ``"numpy"`` (vectorized, portable) or ``"auto"`` (compiled when numba
        imports); None: $FINEGRAIN_ENGINE, else ``"auto"``. ``self.backend`` tells which one
        runs. ``tag_pass`` forces how the numpy engine moves tags: ``"sparse"`` (pushed from
        emitters), ``"dense"`` (gathered over every forward link), or ``"auto"`` (by how many
        links carry tags)."""
        if tag_pass not in ("auto", "sparse", "dense"):
            raise ValueError(f"tag_pass must be 'auto', 'sparse' or 'dense', not {tag_pass!r}")
        kernel = _kernel_module(backend)
        c = network if isinstance(network, CompiledNetwork) else compile_network(network, arbitration=arbitration)
        self.compiled = c
        self.backend = "numpy" if kernel is None else "compiled"
        self._kernel = None
        self._run: Callable[..., tuple[int, int]] | None = None  # the compiled kernel's steps
        if kernel is not None:
            # Laid out once per compiled network, shared by the engines made from it.
            self._kernel = c.kernel_cache.get("kernel") or c.kernel_cache.setdefault("kernel", kernel.KernelNetwork(c))
            self._set_inputs, self._run, self._layout = kernel.set_inputs, kernel.run_steps, self._kernel.plain_layout
            self._input_tags = self._kernel.input_tags
        self._dense_share = {"auto": _SPARSE_TAG_SHARE, "sparse": np.inf, "dense": -1.0}[tag_pass]
        n = c.n_units
        # Units whose T is not empty (may repeat until read); None: not yet read from T (compiled backend).
        self._emitting: np.ndarray | None = np.zeros(0, dtype=np.intp)
        self._arrays(n)
        self._scratch = np.empty(max([op.scratch_size for op in c.activation_ops], default=0))
        tag = np.maximum(c.input_tag, 0)
        self._tag_word = tag // 64
        self._tag_bit = np.left_shift(np.uint64(1), (tag % 64).astype(np.uint64))
        self.steps = 0
        self.settle_limit = c.n_compute + 1  # the most steps ``settle`` runs (computed once: it is read every tick)
        self.clipped_inputs = 0  # input values outside [-1, 1] that were clipped
        # What each unit's last update read (for explaining a held value). Ungated compute units update every
        # step, so the outputs before the last step (``_prev_O``) are theirs; gated units keep the step of their
        # last update and, per link into them, the source output it read.
        gated = np.zeros(n, dtype=bool)
        gated[c.gated_units] = True
        into_gated = gated.take(c.link_target).nonzero()[0]
        # Links into gated units by target, each target's in file order (the kernel's order).
        self._gated_links = into_gated[np.argsort(c.link_target.take(into_gated), kind="stable")]
        self._gated_link_source = c.link_source.take(self._gated_links)
        self._gated_link_target = c.link_target.take(self._gated_links)
        self._gated_at.fill(-1)
        # Clamped units: held at a value every step. ``_stream``: a clamped input's last value from its stream.
        self._hold({})
        self._stream: dict[int, float] = {}
        if state:
            self._import_state(state)

    def _arrays(self, n: int) -> None:
        """The state's arrays: on the compiled backend views of the kernel's four buffers (``KernelState``)."""
        c = self.compiled
        u = int(np.isin(c.link_target, c.gated_units).sum())
        if self._kernel is None:
            # Current state, and a spare of each array that the next step is computed into (then swapped): so
            # the spare of the outputs is the outputs before the last step, what its updates read (``_prev_O``).
            # ``_O`` is each unit's own output. What a disabled behavior's unit sends is held at 0 by compiling
            # the weights of its outgoing links to 0, and ``outputs`` reports 0 for it.
            self._A, self._spare_A, self._O, self._prev_O = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
            self._T = np.zeros((c.n_words, n), dtype=np.uint64)
            self._gated_at = np.zeros(c.gated_units.size, dtype=np.int64)
            self._used = np.zeros(u)
            self._arrived = np.zeros((c.n_words, n), dtype=np.uint64)  # tags received since clear_arrivals()
            return
        self._F, self._W, self._I, self._todo = self._kernel.buffers(c.n_words)
        self._half = 0  # which half of the buffers holds the state
        v = self._kernel.views(0, self._F, self._W, self._I)
        self._A, self._O, self._T, self._spare_A, self._prev_O, self._spare_T = v.A, v.O, v.T, v.nA, v.nO, v.nT
        self._work, self._gated_at, self._used, self._arrived = v.work, v.gated_at, v.used, v.arrived
        self._live = 0  # how many units emit a tag (0: none, the kernel skips the tag gather)

    def _hold(self, held: Mapping[int, float]) -> None:
        """The clamps from now on (units by index, values); on the compiled backend in the kernel's buffers."""
        idx = np.array(list(held), dtype=np.intp)
        val = np.array(list(held.values()), dtype=np.float64)
        if self._kernel is None:
            self._clamp_idx, self._clamp_val = idx, val
            return
        units, values, count = self._kernel.clamp_slots(self._F, self._I)
        m = idx.size
        units[:m], values[:m], self._I[count] = idx, val, m
        self._clamp_idx, self._clamp_val = units[:m], values[:m]

    # --- inputs --------------------------------------------------------------------

    def input_index(self, unit_id: str) -> int:
        i = self.compiled.index.get(unit_id)
        if i is None:
            raise EngineError(f"no unit has the id {unit_id!r}")
        if not self.compiled.is_input[i]:
            raise EngineError(f"unit {unit_id!r} is not an input unit")
        return i

    def set_input(self, unit_id: str, value: float) -> None:
        """Set an input unit now: its links carry the new value and its tag until the next step."""
        self.set_inputs({unit_id: value})

    def set_inputs(self, values: Mapping[str, float]) -> None:
        """Set several input units at once; all are checked before any is set."""
        idx = np.array([self.input_index(u) for u in values], dtype=np.intp)
        vals = np.array([_finite(f"input {u!r}", v) for u, v in values.items()], dtype=np.float64)
        self.set_input_array(idx, vals)

    def set_input_array(self, idx: np.ndarray, values: np.ndarray) -> None:
        """Hot-path form of ``set_inputs``: indices of input units and their values.

        A value that is not finite is refused (``EngineError`` naming the unit; nothing is set); one
        outside [-1, 1] is clipped and counted in ``clipped_inputs``."""
        if idx.size == 0:
            return
        if values.shape != idx.shape:
            raise EngineError(f"set_input_array: {values.shape} values for {idx.shape} inputs")
        if self._run is not None and not self._clamp_idx.size:
            # One compiled call: what the numpy lines below do, without their dozen numpy calls per tick.
            if values.dtype != np.float64:
                values = values.astype(np.float64)
            r, live = self._set_inputs(idx, values, self._half, self._F, self._W, self._I, self._input_tags)
            if r < 0:
                k = -1 - r
                raise EngineError(f"input {self.compiled.unit_ids[idx[k]]!r}: expected a finite number, "
                                  f"got {values[k]!r}")
            self.clipped_inputs += r
            self._emitting = None  # read from T when asked
            self._live += live
            return
        if not np.isfinite(values).all():
            k = int(np.flatnonzero(~np.isfinite(values))[0])
            raise EngineError(f"input {self.compiled.unit_ids[idx[k]]!r}: expected a finite number, "
                              f"got {values[k]!r}")
        a = np.clip(values, -1.0, 1.0)
        self.clipped_inputs += int(np.count_nonzero(a != values))
        self._A[idx] = a
        self._O[idx] = a
        self._T[:, idx] = _ZERO
        self._T[self._tag_word[idx], idx] = self._tag_bit[idx]
        self._emitting = np.concatenate((self._emitters(), idx))
        if self._kernel is not None:
            self._live = int(np.count_nonzero(self._T.any(axis=0)))
            self._written()
        if self._clamp_idx.size:  # a clamped input keeps its value; the stream's is kept for its release
            for k in np.flatnonzero(np.isin(idx, self._clamp_idx)).tolist():
                self._stream[int(idx[k])] = float(a[k])
            self._A[self._clamp_idx] = self._O[self._clamp_idx] = self._clamp_val

    # --- stepping --------------------------------------------------------------------

    def step(self, n: int = 1) -> None:
        """Run ``n`` synchronous steps."""
        if self._run is not None:
            self._kernel_steps(n, False)
            return
        for _ in range(n):
            self._step()

    def settle(self, max_steps: int | None = None) -> int:
        """Step until no unit emits a tag (at most compute units + 1 steps); return the steps run."""
        limit = self.settle_limit if max_steps is None else max_steps
        if self._run is not None:
            return self._kernel_steps(limit, True) if self._live else 0
        k = 0
        while k < limit and self._emitters().size:
            self._step()
            k += 1
        return k

    def _kernel_steps(self, steps: int, until_quiet: bool) -> int:
        """Up to ``steps`` steps in one kernel call (``until_quiet``: stop when no unit emits)."""
        if steps <= 0:
            return 0
        assert self._run is not None
        k, self._live = self._run(steps, until_quiet, self._live, self.steps, self._half, self._F, self._W, self._I,
                                  self._todo, self._layout)
        if k % 2:
            self._swap()
        self._emitting = None
        self.steps += k
        return k

    def _swap(self) -> None:
        """The kernel's state ended in the spares (an odd number of steps)."""
        self._half ^= 1
        self._A, self._spare_A = self._spare_A, self._A
        self._O, self._prev_O = self._prev_O, self._O
        self._T, self._spare_T = self._spare_T, self._T

    def _emitters(self) -> np.ndarray:
        if self._emitting is None:
            # numpy's stubs type any(axis=0) as possibly a scalar
            self._emitting = (self._T[0] != 0 if self.compiled.n_words == 1 else self._T.any(axis=0)).nonzero()[0]  # type: ignore[misc]
        return self._emitting

    def _step(self) -> None:
        c = self.compiled
        keep = self._tag_pass()
        new_A, new_O = self._spare_A, self._prev_O
        self._note_updates(keep)

        # Values: O_i * W_ij on every link, reduced per target by its activation class.
        if c.gather_once:  # small networks: one gather for all classes saves calls
            x = self._O.take(c.value_source, mode="clip")
            x *= c.value_weight
            for reduce in c.activation_ops:
                reduce.reduce_gathered(x, new_A)
        else:
            for reduce in c.activation_ops:
                reduce(self._O, c.value_source, c.value_weight, new_A, self._scratch)
        new_A[c.unlinked_compute] = 0.0
        if c.priority is not None:
            self._priority(new_A)
        if c.wta is not None:
            self._winner_take_all(new_A)
        new_A.clip(-1.0, 1.0, out=new_A)
        f = c.affine
        if f.gain is not None:
            np.multiply(new_A, f.gain, out=new_O)
        else:
            np.copyto(new_O, new_A)
        if f.bias is not None:
            np.add(new_O, f.bias, out=new_O)
        if f.floor is not None:
            np.maximum(new_O, f.floor, out=new_O)
        for op in c.output_ops:
            new_O[op.units] = _OUTPUT[op.fn](new_A[op.units], **op.params)
        new_O.clip(-1.0, 1.0, out=new_O)

        # Units that do not update (inputs, gated units without their tag) keep their state.
        new_A[keep] = self._A[keep]
        new_O[keep] = self._O[keep]
        if self._clamp_idx.size:
            new_A[self._clamp_idx] = new_O[self._clamp_idx] = self._clamp_val
        self._A, self._spare_A = new_A, self._A
        self._O, self._prev_O = new_O, self._O
        self.steps += 1

    def _note_updates(self, keep: np.ndarray) -> None:
        """Before the value pass: the units that update in this step, and the outputs their links read."""
        c = self.compiled
        if keep is c.quiet_keep or not c.gated_units.size:  # no gated unit updates
            return
        upd = np.ones(c.n_units, dtype=bool)
        upd[keep] = False
        self._gated_at[upd.take(c.gated_units)] = self.steps + 1
        links = upd.take(self._gated_link_target).nonzero()[0]
        self._used[links] = self._O.take(self._gated_link_source.take(links))

    def _tag_pass(self) -> np.ndarray:
        """Move tags one link; return the units that keep their state in this step."""
        c = self.compiled
        received = self._received_tags()
        assert self._emitting is not None  # the numpy engine always holds its emitters
        if received is None:
            if self._emitting.size:
                self._T.fill(0)
                self._emitting = self._emitting[:0]
            return c.quiet_keep
        # Only gated units can differ from "ungated compute units update".
        g = c.gated_units
        hit = received[0].take(g) & c.gate_of_gated[0]
        for w in range(1, c.n_words):
            hit |= received[w].take(g) & c.gate_of_gated[w]
        update = c.compute_ungated.copy()
        update[g] = hit.astype(bool)
        if c.wta is not None:
            self._join_wta_groups(update, received)
        keep = (~update).nonzero()[0]
        self._arrived |= received
        received[:, keep] = _ZERO  # a unit that does not update emits nothing: the tag stops there
        self._T = received
        # numpy's stubs type any(axis=0) as possibly a scalar
        self._emitting = (received[0] != 0 if c.n_words == 1 else received.any(axis=0)).nonzero()[0]  # type: ignore[misc]
        return keep

    def _winner_take_all(self, new_A: np.ndarray) -> None:
        g = self.compiled.wta
        assert g is not None
        score = new_A[g.units]
        best = np.maximum.reduceat(score, g.starts)
        # Ties go to the lowest group index: the first position holding the group's best.
        first = np.minimum.reduceat(np.where(score == best[g.segment], g.position, score.size), g.starts)
        new_A[g.units] = 0.0
        new_A[g.units[first]] = 1.0

    def _priority(self, new_A: np.ndarray) -> None:
        """Replace the fusion group's sums by the command of the highest-ranked active behavior."""
        p = self.compiled.priority
        assert p is not None
        prefs, _, winner = _priority_command(p, self._O)
        new_A[p.fusion_units] = 0.0
        if winner is not None:
            new_A[p.fusion_units[prefs[winner].argmax()]] = 1.0

    def arbitration_state(self) -> dict[str, object]:
        """Under priority arbitration: each behavior's best choice, whether it is active, and
        which one commands, from the current outputs."""
        p = self.compiled.priority
        if p is None:
            return {"arbitration": "fusion"}
        prefs, active, winner = _priority_command(p, self._O)
        ids = self.compiled.unit_ids
        return {"arbitration": "priority", "commanding": None if winner is None else p.behaviors[winner],
                "behaviors": {b: {"best": ids[p.fusion_units[int(prefs[r].argmax())]], "active": bool(active[r])}
                              for r, b in enumerate(p.behaviors)}}

    def _join_wta_groups(self, update: np.ndarray, received: np.ndarray) -> None:
        """A group's wta units update together and pass on the union of what they received."""
        g = self.compiled.wta
        assert g is not None
        update[g.units] = np.logical_or.reduceat(update[g.units], g.starts)[g.segment]
        for row in received:
            row[g.units] = np.bitwise_or.reduceat(row[g.units], g.starts)[g.segment]

    def _received_tags(self) -> np.ndarray | None:
        """``In_j`` for every unit as (words, n) bitsets, or None when no tag is in flight."""
        src = self._emitters()
        if src.size == 0:
            return None
        c = self.compiled
        counts = c.fwd_count[src]
        total = int(np.add.reduce(counts))
        if total == 0:
            return None
        T = self._T
        received = np.zeros(T.shape, dtype=np.uint64)
        if total > self._dense_share * c.fwd_source.size:
            # Dense: OR over every forward link, grouped by target.
            for w in range(c.n_words):
                c.fwd_reduce(T[w], c.fwd_reduce_source, None, received[w])
            return received
        # Sparse: push from the emitters along their forward links only. Repeated emitters
        # (an input set twice) only repeat an OR.
        first = c.fwd_ptr[src]
        offset = counts.cumsum() - counts
        links = np.arange(total) + (first - offset).repeat(counts)
        tgt = c.fwd_target[links]
        for w in range(c.n_words):
            tags = T[w].take(src).repeat(counts)
            bits = int(np.bitwise_or.reduce(tags))
            if bits.bit_count() > _FEW_TAGS:
                np.bitwise_or.at(received[w], tgt, tags)
                continue
            row = received[w]
            while bits:  # few tags in flight: one fancy OR per tag, repeats harmless
                bit = bits & -bits
                bits ^= bit
                b = np.uint64(bit)
                row[tgt[(tags & b).astype(bool)]] |= b
        return received

    # --- read-out ----------------------------------------------------------------------

    @property
    def activations(self) -> np.ndarray:
        """Every unit's activation, in units order (a copy)."""
        return self._A.copy()

    @property
    def outputs(self) -> np.ndarray:
        """Every unit's output, in units order (a copy); 0 for units of a disabled behavior."""
        c = self.compiled
        return np.where(c.disabled, 0.0, self._O) if c.disabled_units.size else self._O.copy()

    @property
    def emitting(self) -> np.ndarray:
        """Indices of the units that emit at least one tag now, ascending."""
        return np.unique(self._emitters())

    def tags_of(self, i: int) -> frozenset[str]:
        return self._tag_names_of(self._T[:, i])

    def _tag_names_of(self, words: np.ndarray) -> frozenset[str]:
        names = self.compiled.tag_names
        out = []
        for w in range(self.compiled.n_words):
            word = int(words[w])
            while word:
                b = (word & -word).bit_length() - 1
                out.append(names[64 * w + b])
                word &= word - 1
        return frozenset(out)

    def tags(self) -> dict[str, list[str]]:
        """The units emitting tags now, each with its sorted tag names."""
        if not self._emitters().size:  # settled: the usual case between ticks
            return {}
        ids = self.compiled.unit_ids
        return {ids[i]: sorted(self.tags_of(i)) for i in self.emitting.tolist()}

    def activation(self, unit_id: str) -> float:
        return float(self._A[self._index(unit_id)])

    def output(self, unit_id: str) -> float:
        i = self._index(unit_id)
        return 0.0 if self.compiled.disabled[i] else float(self._O[i])

    def _index(self, unit_id: str) -> int:
        try:
            return self.compiled.index[unit_id]
        except KeyError:
            raise EngineError(f"no unit has the id {unit_id!r}") from None

    # --- explaining: what the last update of each unit used, and what arrived ------------------

    @property
    def updated_at(self) -> np.ndarray:
        """Per unit, the step (``steps`` after it) at which it last updated; -1 for inputs and for units
        that have not updated since this engine began (a copy)."""
        c = self.compiled
        out = np.full(c.n_units, -1, dtype=np.int64)
        if self.steps:
            out[c.compute_ungated] = self.steps
        out[c.gated_units] = self._gated_at
        return out

    def last_contributions(self) -> np.ndarray:
        """Per link in file order, ``O_i * W_ij`` as the target's last update read it (0 before one; 0 from a
        unit of a disabled behavior). For a ``sum`` unit they add up to its activation before clipping."""
        c = self.compiled
        w = np.where(c.disabled.take(c.link_source), 0.0, c.link_weight) if c.disabled_units.size else c.link_weight
        used = self._prev_O.take(c.link_source) if self.steps else np.zeros(c.link_source.size)
        used[self._gated_links] = self._used
        return used * w

    def arrived_tags(self, i: int) -> frozenset[str]:
        """The tags that reached unit ``i`` along a forward link since ``clear_arrivals`` (whether or not the
        unit updated on them)."""
        return self._tag_names_of(self._arrived[:, i])

    def clear_arrivals(self) -> None:
        self._arrived.fill(0)

    # --- clamps: a unit held at a value ----------------------------------------------------------

    @property
    def clamps(self) -> dict[int, float]:
        """Clamped units by index, with their values."""
        return dict(zip(self._clamp_idx.tolist(), self._clamp_val.tolist(), strict=True))

    def clamp(self, index: int, value: float) -> None:
        """Hold unit ``index``'s activation and output at ``value`` (in [-1, 1]) from now on, whatever its links
        and its stream say. Tags are not changed by holding: a compute unit passes on what it receives as it
        would; a clamped input emits its tag now (so that gated units downstream take the value) and whenever
        its stream sets it, carrying the clamped value."""
        i = self._unit_index(index)
        v = _finite(f"clamp of {self.compiled.unit_ids[i]!r}", value)
        if not -1.0 <= v <= 1.0:
            raise EngineError(f"clamp of {self.compiled.unit_ids[i]!r}: expected a value from -1 to 1, got {v!r}")
        if self.compiled.is_input[i] and i not in self._stream:
            self._stream[i] = float(self._A[i])
        held = self.clamps
        held[i] = v
        self._hold(held)
        self._A[i] = self._O[i] = v
        if self.compiled.is_input[i]:
            self._emit(i)  # which also marks the state written
        else:
            self._written()

    def release(self, index: int) -> None:
        """Let unit ``index`` go: an input takes its stream's last value again and emits its tag (so the
        network takes it up as a new reading); a compute unit is computed again at its next update."""
        i = self._unit_index(index)
        held = self.clamps
        if held.pop(i, None) is None:
            return
        self._hold(held)
        if self.compiled.is_input[i]:
            self._A[i] = self._O[i] = self._stream.pop(i, 0.0)
            self._emit(i)  # which also marks the state written
        else:
            self._written()  # computed at its next update, though none of its sources changed

    def _unit_index(self, index: int) -> int:
        n = self.compiled.n_units
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index < n:
            raise EngineError(f"no unit has the index {index!r}")
        return int(index)

    def _written(self) -> None:
        """The state was written here, not by the kernel: its next step computes every unit."""
        if self._kernel is not None:
            self._kernel.forget(self._work)

    def _emit(self, i: int) -> None:
        self._written()
        self._T[:, i] = _ZERO
        self._T[self._tag_word[i], i] = self._tag_bit[i]
        self._emitting = np.concatenate((self._emitters(), np.array([i], dtype=np.intp)))
        if self._kernel is not None:  # the kernel moves tags only while it counts emitters
            self._live = int(np.count_nonzero(self._T.any(axis=0)))

    # --- state: a value to go back to (the recorder's keyframes) ----------------------------------

    # Not in the state: the compiled network and what is made of it (the backend, the kernel's layout and its
    # calls, the tag pass's choice, the tag bits, the settle limit, the links into gated units), and scratch
    # (the spares each step is computed into, the kernel's work lists: ``restore`` has the next step compute
    # every unit, which never reads them; the units emitting, read from ``T`` again).
    # On the compiled backend the state's arrays are views of the kernel's buffers (``_F``, ``_W``, ``_I``; which half
    # holds the state: ``_half``), and so are the clamps.
    STATIC = frozenset({"compiled", "backend", "_kernel", "_set_inputs", "_run", "_layout", "_input_tags",
                        "_dense_share"})
    DERIVED = frozenset({"_spare_A", "_spare_T", "_todo", "_work", "_scratch", "_emitting", "_tag_word",
                         "_tag_bit", "settle_limit", "_gated_links", "_gated_link_source", "_gated_link_target",
                         "_F", "_W", "_I", "_half"})

    def state(self) -> EngineState:
        return EngineState(
            _frozen(self._A), _frozen(self._O), _frozen(self._T),
            self._live if self._kernel is not None else int(np.unique(self._emitters()).size),
            self.steps, self.clipped_inputs, _frozen(self._prev_O), _frozen(self._gated_at), _frozen(self._used),
            _frozen(self._arrived), _frozen(self._clamp_idx), _frozen(self._clamp_val), tuple(self._stream.items()))

    def restore(self, state: EngineState) -> None:
        """Into ``state`` (of an engine of the same compiled network): it steps on exactly as the engine the state
        was taken of. ``EngineError`` (nothing changed) for a state of another network's shape."""
        c = self.compiled
        if state.T.shape != self._T.shape or state.used.shape != self._used.shape:
            raise EngineError(f"Engine.restore: the state is of {state.A.size} units, {state.T.shape[0]} tag words "
                              f"and {state.used.size} links into gated units; this engine's network has "
                              f"{c.n_units}, {c.n_words} and {self._used.size}")
        for mine, theirs in ((self._A, state.A), (self._O, state.O), (self._T, state.T),
                             (self._prev_O, state.prev_O), (self._gated_at, state.gated_at), (self._used, state.used),
                             (self._arrived, state.arrived)):
            np.copyto(mine, theirs)  # in place: on the compiled backend they are views of the kernel's buffers
        self._hold(dict(zip(state.clamp_idx.tolist(), state.clamp_val.tolist(), strict=True)))
        self._stream = dict(state.stream)
        self.steps, self.clipped_inputs = state.steps, state.clipped_inputs
        self._emitting = None
        if self._kernel is not None:
            self._live = state.live
        self._written()

    # --- state carried across a recompile ------------------------------------------------

    def export_state(self) -> dict[str, UnitState]:
        ids = self.compiled.unit_ids
        emitting = set(self._emitters().tolist())
        return {
            ids[i]: UnitState(float(self._A[i]), float(self._O[i]), self.tags_of(i) if i in emitting else frozenset())
            for i in range(len(ids))
        }

    def _import_state(self, state: Mapping[str, UnitState]) -> None:
        """Take over the state of units that still exist (by id); tags that still exist stay in flight."""
        c = self.compiled
        for uid, s in state.items():
            i = c.index.get(uid)
            if i is None:
                continue
            self._A[i] = _finite(f"state of {uid!r}", s.activation)
            self._O[i] = _finite(f"state of {uid!r}", s.output)
            for t in s.tags:
                if t in c.tag_names:
                    w, bit = c.tag_bit(t)
                    self._T[w, i] |= bit
        self._emitting = np.flatnonzero(self._T.any(axis=0))
        if self._kernel is not None:
            self._live = self._emitting.size
            self._written()


def _priority_command(p, own_outputs: np.ndarray) -> tuple[np.ndarray, np.ndarray, int | None]:
    """Preferences per behavior (rows, by rank) and choice, who is active, and who commands."""
    prefs = np.zeros((len(p.behaviors), p.fusion_units.size))
    np.add.at(prefs, (p.link_row, p.link_col), own_outputs.take(p.link_source) * p.link_weight)
    with np.errstate(invalid="ignore"):  # a nan threshold: that rule is not the behavior's
        active = ((prefs.max(axis=1) > p.best_above) | (prefs[:, p.center] < p.center_below)) & p.enabled
    if active.any():
        return prefs, active, int(active.argmax())
    # Nobody inhibits: the lowest-ranked enabled behavior's line passes.
    enabled = np.flatnonzero(p.enabled)
    return prefs, active, int(enabled[-1]) if enabled.size else None


def _threshold(a: np.ndarray, theta: np.ndarray, high: np.ndarray, low: np.ndarray) -> np.ndarray:
    return np.where(a >= theta, high, low)


def _tanh(a: np.ndarray, gain: np.ndarray) -> np.ndarray:
    return np.tanh(gain * a)


def _interp(a: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """One piecewise curve shared by all these units (np.interp: constant beyond the ends)."""
    return np.interp(a, xp, fp)


def _piecewise(a: np.ndarray, xs: np.ndarray, ys: np.ndarray, last: np.ndarray, flat: np.ndarray,
               safe: bool) -> np.ndarray:
    """``xs``, ``ys``: (points, units), padded by repeating each unit's last point.

    When ``safe`` (no slope can overflow), np.interp's own arithmetic, ``slope*(A - x0) + y0``, so that a
    unit gives the same value whichever path its curve takes (a threshold after it must not flip on the
    last bit); otherwise ``(1-t)*y0 + t*y1``, which cannot overflow to inf - inf."""
    # Segment k with x_k <= A < x_{k+1}, clamped to the last segment.
    k = np.zeros(a.size, dtype=np.intp)
    for row in xs[1:-1]:
        k += a >= row
    np.minimum(k, last, out=k)
    at = k * a.size + flat
    x_flat, y_flat = xs.ravel(), ys.ravel()
    x0, x1 = x_flat[at], x_flat[at + a.size]
    y0, y1 = y_flat[at], y_flat[at + a.size]
    if safe:
        y = (y1 - y0) / (x1 - x0) * (a - x0) + y0
        y = np.where(a == x0, y0, y)
        # Constant beyond the ends, as np.interp.
        return np.where(a <= xs[0], ys[0], np.where(a >= x_flat[(last + 1) * a.size + flat], y1, y))
    t = ((a - x0) / (x1 - x0)).clip(0.0, 1.0)
    return (1.0 - t) * y0 + t * y1


_OUTPUT: dict[str, Callable[..., np.ndarray]] = {"threshold": _threshold, "tanh": _tanh, "piecewise": _piecewise,
                                                  "interp": _interp}
