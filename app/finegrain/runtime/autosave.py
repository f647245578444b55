"""Autosave: the running network written to one file every few accepted changes, and at shutdown.

A thread of its own watches the runtime's revision (through snapshots, like
any reader) and saves through ``Runtime.save``: atomic, with a backup. A
failed save is reported (``last_error``, and on stderr) and retried at the
next change; it never stops anything.
"""

from __future__ import annotations

import sys
import threading

from .runtime import Runtime


class Autosaver:
    """Saves ``runtime``'s network to ``name`` (under its store) every ``every`` changes."""

    def __init__(self, runtime: Runtime, name: str, every: int = 5, poll_s: float = 0.5):
        if every < 1:
            raise ValueError(f"autosave every: expected at least 1 change, got {every}")
        if runtime.store is None:
            raise ValueError("autosave: the runtime has no networks folder (saving is off)")
        runtime.store.resolve(name)  # a bad name fails now, at start-up
        self.runtime, self.name, self.every, self.poll_s = runtime, name, every, poll_s
        self.saved_revision = runtime.snapshot().revision
        self.saves = 0
        self.last_error: str | None = None
        self._failed_revision: int | None = None  # retried only once the network changes again
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="finegrain-autosave", daemon=True)

    def start(self) -> "Autosaver":
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop, saving what is not saved yet."""
        self._stop.set()
        self._thread.join(5.0)
        self.save_if_changed(at_least=1)

    def save_if_changed(self, at_least: int) -> bool:
        rev = self.runtime.snapshot().revision
        if rev - self.saved_revision < at_least or rev == self._failed_revision:
            return False
        try:
            self.saved_revision = self.runtime.save(self.name)["revision"]
        except Exception as exc:  # a full disk, a folder gone: report, retry at the next change  # noqa: BLE001
            self._failed_revision = rev
            self.last_error = f"{type(exc).__name__}: {exc}"
            print(f"finegrain: autosave to {self.name} failed: {self.last_error}", file=sys.stderr, flush=True)
            return False
        self.saves += 1
        self.last_error, self._failed_revision = None, None
        return True

    def _run(self) -> None:
        while not self._stop.wait(self.poll_s):
            self.save_if_changed(at_least=self.every)
