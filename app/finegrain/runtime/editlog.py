"""The edit log: the running network by revision, undo and redo, and any past revision rebuilt from its changes.

Every accepted change (an edit or a batch, an import, an undo, a redo) makes
one new revision. The log keeps the network of the current revision, the undo
log (``undo.UndoLog``) and, for each revision since the oldest one the
recording still shows (``keep_from``), how it was made from the one before:
the undo entry's difference (the same object the undo log holds) run forwards
or backwards, or a ``Swap`` of two whole big networks. A past revision's
network is rebuilt from the nearest one at hand through those changes
(``network_at``) and compiled again (``compiled_at``); the last few are kept.
So the recording names revisions by number, and a recorded revision costs what
its edit changed, not a copy of the network or of its compiled form.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from finegrain.engine import CompiledNetwork, compile_network
from finegrain.model import Network, network_to_data, validate_network

from .edits import BaseEdit, EditError, ReplaceNetwork, apply_edits, describe
from .undo import Change, Entry, Swap, UndoLog, big_swap, difference

REBUILT_KEPT = 4  # past revisions' networks (and compiled forms) kept once rebuilt: scrubbing back and forth

# Runs a network from now on (the runtime recompiles and carries the units' state over); raises: nothing changed.
Install = Callable[[Network, int], None]


class PreconditionFailed(Exception):
    """``If-Match`` named a revision that is not the current one."""


@dataclass(frozen=True)
class _Step:
    """How a revision was made from the one before: ``change`` run forwards (an edit, a redo) or backwards
    (an undo)."""

    change: Change | Swap
    forwards: bool

    def after(self, before: Any) -> Any:
        """The revision's data from the one before's (for a ``Swap``: its network, whatever came before)."""
        c = self.change
        if isinstance(c, Swap):
            return c.new if self.forwards else c.old
        return c.forward(before) if self.forwards else c.backward(before)

    def before(self, after: Any) -> Any:
        c = self.change
        if isinstance(c, Swap):
            return c.old if self.forwards else c.new
        return c.backward(after) if self.forwards else c.forward(after)


class EditLog:
    """The network by revision: apply, undo, redo, the history, and past revisions (``network_at``)."""

    def __init__(self, network: Network, undo: UndoLog | None = None):
        self._network, self._revision = network, 0
        self.undo_log = undo if undo is not None else UndoLog()
        self._steps: OrderedDict[int, _Step] = OrderedDict()  # revision -> how it was made from revision - 1
        self._rebuilt: OrderedDict[int, Network] = OrderedDict()
        self._compiled: OrderedDict[tuple[int, str], CompiledNetwork] = OrderedDict()
        self._live: tuple[int, str, CompiledNetwork] | None = None  # what runs now: never compiled again
        self._lock = threading.RLock()  # the runtime's thread changes the log; any thread reads past revisions

    @property
    def revision(self) -> int:
        return self._revision

    @property
    def network(self) -> Network:
        return self._network

    # --- changes (the runtime's thread) ---------------------------------------------------------------

    def apply(self, batch: Sequence[BaseEdit], install: Install, expected_revision: int | None = None) -> Entry:
        """Apply ``batch`` atomically as one new revision: the edits change a copy of the network's data, the
        result is validated once and handed to ``install``; then the undo entry is recorded. Raises
        ``PreconditionFailed``, ``EditError``, ``NetworkError`` or ``install``'s error: then nothing changed."""
        if expected_revision is not None and expected_revision != self._revision:
            raise PreconditionFailed(f"the network is at revision {self._revision}, not {expected_revision}")
        change: Change | Swap
        if len(batch) == 1 and isinstance(batch[0], ReplaceNetwork) and big_swap(self._network, batch[0].network):
            new_net = batch[0].network  # validated when it was made
            change = Swap(self._network, new_net)
        else:
            old = network_to_data(self._network)
            new_net, new = apply_edits(self._network, batch, old)
            change = difference(old, new)
        entry = Entry(describe(batch), tuple(e.op_name for e in batch), change)
        self._commit(new_net, _Step(change, forwards=True), install)
        self.undo_log.record(entry)
        return entry

    def undo(self, install: Install) -> Entry:
        """Undo the last change (``EditError`` when there is none); a new revision."""
        return self._move(self.undo_log.undo, self.undo_log.redo, "undo", install)

    def redo(self, install: Install) -> Entry:
        return self._move(self.undo_log.redo, self.undo_log.undo, "redo", install)

    def _move(self, source: list[Entry], dest: list[Entry], what: str, install: Install) -> Entry:
        if not source:
            raise EditError(f"nothing to {what}")
        entry = source[-1]
        step = _Step(entry.change, forwards=what == "redo")
        new = step.after(self._network if isinstance(entry.change, Swap) else network_to_data(self._network))
        self._commit(new if isinstance(new, Network) else validate_network(new), step, install)
        dest.append(source.pop())
        return entry

    def _commit(self, new: Network, step: _Step, install: Install) -> None:
        install(new, self._revision + 1)  # raises: nothing changed
        with self._lock:
            self._revision += 1
            self._network = new
            self._steps[self._revision] = step

    def running(self, revision: int, arbitration: str, compiled: CompiledNetwork) -> None:
        """``revision`` runs as ``compiled`` under ``arbitration`` (kept while it runs: never compiled again)."""
        with self._lock:
            self._live = (revision, arbitration, compiled)

    def keep_from(self, revision: int) -> None:
        """Forget how revisions up to ``revision`` were made: nothing older than it is shown any more."""
        with self._lock:
            while self._steps and next(iter(self._steps)) <= revision:
                self._steps.popitem(last=False)

    # --- reading --------------------------------------------------------------------------------------

    def history(self, last: int | None = None) -> dict[str, Any]:
        """The undo log, newest first: ``{"undo": [{"text", "ops"}], "redo": [...], "bytes"}``."""
        return {**self.undo_log.history(last), "bytes": self.undo_log.bytes}

    def recent(self, n: int) -> tuple[str, ...]:
        """The last ``n`` undo entries' texts, newest first."""
        return tuple(e.text for e in self.undo_log.undo[:-n - 1:-1])

    @property
    def next_redo(self) -> str | None:
        return self.undo_log.redo[-1].text if self.undo_log.redo else None

    def network_at(self, revision: int) -> Network:
        """The network of ``revision`` (now or since ``keep_from``), rebuilt from the nearest one at hand."""
        with self._lock:
            if revision == self._revision:
                return self._network
            hit = self._rebuilt.get(revision)
            if hit is not None:
                self._rebuilt.move_to_end(revision)
                return hit
            if not (revision >= 0 and all(r in self._steps for r in range(revision + 1, self._revision + 1))):
                raise LookupError(f"revision {revision} is no longer kept (the log goes back to revision "
                                  f"{next(iter(self._steps), self._revision + 1) - 1})")
            start = min((r for r in (*self._rebuilt, self._revision) if r > revision), key=lambda r: r - revision)
            at: Any = self._network if start == self._revision else self._rebuilt[start]
            for r in range(start, revision, -1):
                step = self._steps[r]
                at = step.before(at if isinstance(step.change, Swap) or not isinstance(at, Network)
                                 else network_to_data(at))
            net = at if isinstance(at, Network) else validate_network(at)
            self._rebuilt[revision] = net
            while len(self._rebuilt) > REBUILT_KEPT:
                self._rebuilt.popitem(last=False)
            return net

    def compiled_at(self, revision: int, arbitration: str) -> CompiledNetwork:
        """The compiled form of ``revision`` under ``arbitration``: the one that runs, else compiled again."""
        with self._lock:
            if self._live is not None and self._live[:2] == (revision, arbitration):
                return self._live[2]
            key = (revision, arbitration)
            hit = self._compiled.get(key)
            if hit is None:
                hit = self._compiled[key] = compile_network(self.network_at(revision), arbitration=arbitration)
                while len(self._compiled) > REBUILT_KEPT:
                    self._compiled.popitem(last=False)
            self._compiled.move_to_end(key)
            return hit
