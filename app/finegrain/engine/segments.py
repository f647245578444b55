"""Per-target reductions over links, laid out once at compile time.

Every target's links are reduced in file order with one ufunc (add, multiply,
maximum, minimum, bitwise_or). Two layouts do the same arithmetic:

- ``reduceat``: the links of each target side by side; one numpy call, but
  numpy pays about 15 ns per segment. Best for small networks.
- ``columns``: column k holds the k-th link of every target that has one,
  targets ordered by falling in-degree, so each column is a prefix of the
  previous one and is folded in with one vectorized call. One call per
  column, no per-segment cost: best when there are many targets of modest
  in-degree (measured 3x faster than reduceat at 100,000 targets and
  1,000,000 links).

Both accumulate each target's values strictly in file order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernel import column_layout, counting_order

# Choose columns when the per-segment cost of reduceat (~15 ns) exceeds the per-call cost
# of the columns (~1.5 us each).
_SEGMENTS_PER_COLUMN = 100


@dataclass(frozen=True)
class SegmentReduce:
    """Reduce, per target, values gathered along the links laid out in ``lo:hi``."""

    ufunc: np.ufunc
    lo: int
    hi: int
    targets: np.ndarray  # unit per segment, in this plan's order
    starts: np.ndarray | None  # reduceat layout: segment starts relative to lo
    columns: tuple[tuple[int, int], ...]  # columns layout: absolute (start, length) of each column

    @property
    def scratch_size(self) -> int:
        return 2 * self.columns[0][1] if self.columns else 0

    def __call__(self, source: np.ndarray, index: np.ndarray, weight: np.ndarray | None, out: np.ndarray,
                 scratch: np.ndarray | None = None) -> None:
        """``out[target] = reduce over the target's links of source[index] (* weight)``.

        ``index`` and ``weight`` are laid out by this plan (the plan reads its
        slice ``lo:hi``). In the columns layout each column is gathered,
        weighted and folded in while it is still in cache; ``scratch`` (twice
        the longest column, of the source's dtype) saves allocating per call.
        """
        if self.starts is not None:
            x = source.take(index[self.lo : self.hi], mode="clip")
            if weight is not None:
                x *= weight[self.lo : self.hi]
            out[self.targets] = self.ufunc.reduceat(x, self.starts)
            return
        (start, length), *rest = self.columns
        if scratch is None or scratch.size < 2 * length or scratch.dtype != source.dtype:
            scratch = np.empty(2 * length, dtype=source.dtype)
        acc, buf = scratch[:length], scratch[length : 2 * length]
        np.take(source, index[start : start + length], out=acc, mode="clip")
        if weight is not None:
            acc *= weight[start : start + length]
        for start, length in rest:
            col = buf[:length]
            np.take(source, index[start : start + length], out=col, mode="clip")
            if weight is not None:
                np.multiply(col, weight[start : start + length], out=col)
            head = acc[:length]
            self.ufunc(head, col, out=head)
        out[self.targets] = acc

    def reduce_gathered(self, x: np.ndarray, out: np.ndarray) -> None:
        """The reduceat layout on values already gathered for the whole shared array."""
        assert self.starts is not None  # called only when every plan has the reduceat layout
        out[self.targets] = self.ufunc.reduceat(x[self.lo : self.hi], self.starts)


def stable_order(key: np.ndarray, bound: int) -> np.ndarray:
    """``np.argsort(key, kind="stable")`` for integer keys in ``[0, bound)``, faster: by counting in the compiled
    kernel (a few ms for a million keys), or, when the bound is far above the keys' count, by sorting the keys
    packed with their positions (numpy's vectorized sort of plain integers, several times faster than an
    argsort)."""
    m = key.size
    if m == 0:
        return np.zeros(0, dtype=np.intp)
    if bound <= 4 * m + 65536 and 0 <= int(key.min()) and int(key.max()) < bound:
        return counting_order(key.astype(np.int64, copy=False), int(bound))
    if bound * m >= 2**62:  # would overflow: the plain way
        return np.argsort(key, kind="stable")
    packed = np.sort(key.astype(np.int64) * m + np.arange(m, dtype=np.int64))
    return (packed % m).astype(np.intp)


def plan_segments(ufunc: np.ufunc, link_ids: np.ndarray, link_target: np.ndarray, lo: int,
                  force: str | None = None) -> tuple[SegmentReduce, np.ndarray]:
    """Lay out ``link_ids`` (any order; file order is kept per target) for one reduction.

    Returns the plan, whose slice starts at ``lo`` of the shared array, and the
    link ids in the order the plan expects them.
    """
    link_ids = np.sort(link_ids)
    tgt = link_target[link_ids]
    return plan_by_target(ufunc, link_ids[stable_order(tgt, int(tgt.max()) + 1 if tgt.size else 1)], link_target,
                          lo, force)


def plan_by_target(ufunc: np.ufunc, by_target: np.ndarray, link_target: np.ndarray, lo: int,
                   force: str | None = None, tgt_sorted: np.ndarray | None = None) -> tuple[SegmentReduce, np.ndarray]:
    """``plan_segments`` of links already ordered by target, each target's in file order (a selection of
    one such order of all links keeps it: the compile sorts once for all its plans). ``tgt_sorted``:
    ``link_target[by_target]`` if the caller has it."""
    if tgt_sorted is None:
        tgt_sorted = link_target[by_target]
    if tgt_sorted.size == 0:
        return SegmentReduce(ufunc, lo, lo, np.zeros(0, np.intp), np.zeros(0, np.intp), ()), by_target
    first = np.flatnonzero(np.r_[True, tgt_sorted[1:] != tgt_sorted[:-1]])
    targets = tgt_sorted[first]
    degree = np.diff(np.r_[first, tgt_sorted.size])
    mode = force or ("columns" if targets.size > _SEGMENTS_PER_COLUMN * int(degree.max()) else "reduceat")
    if mode == "reduceat":
        return SegmentReduce(ufunc, lo, lo + by_target.size, targets, first.astype(np.intp), ()), by_target
    # columns: targets by falling degree (stable), then link k of each target in column k
    top = int(degree.max())
    rank_of_segment = stable_order(top - degree, top + 1)
    seg_rank = np.empty_like(rank_of_segment)
    seg_rank[rank_of_segment] = np.arange(rank_of_segment.size)
    # Column k holds the targets of degree > k, which are the first lengths[k] by rank: link k of the target of
    # rank r goes to offsets[k] + r (a scatter instead of sorting by (position, rank)).
    lengths = np.cumsum(np.bincount(degree)[::-1])[::-1][1:]  # targets of degree > k, k = 0 .. top-1
    offsets = np.r_[0, np.cumsum(lengths)[:-1]]
    layout = column_layout(by_target, first, degree, seg_rank, offsets)
    columns = tuple((int(o), int(m)) for o, m in zip(lo + offsets, lengths, strict=True))
    plan = SegmentReduce(ufunc, lo, lo + layout.size, targets[rank_of_segment].astype(np.intp), None, columns)
    return plan, layout

