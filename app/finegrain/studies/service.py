"""Studies for a server: each runs in a thread of its own (its episodes on a process pool), while the live
simulation goes on; it can be asked how far it is, and cancelled. One ``StudyService`` per server."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from .report import study_json
from .runner import ResolvedStudy, default_workers, resolve, run_study
from .spec import StudySpec
from .store import Store


class StudyService:
    """Starts, watches and cancels the studies of one store. ``workers`` per study (default: one fewer than the
    cores, so the live loop keeps a core)."""

    def __init__(self, store: Store, workers: int | None = None, base: Path | None = None):
        self.store = store
        self.workers = workers if workers is not None else default_workers(leave_one=True)
        self.base = base
        self._lock = threading.Lock()
        self._running: dict[str, tuple[threading.Thread, threading.Event]] = {}
        self._progress: dict[str, tuple[int, int]] = {}

    def start(self, spec: StudySpec) -> str:
        """Store the spec's networks as versions and start the study (or resume it); its id. Errors in the
        spec (a missing file or version) are raised here, before anything runs."""
        study = resolve(spec, self.store, self.base)
        with self._lock:
            if study.id in self._running and self._running[study.id][0].is_alive():
                return study.id
            cancel = threading.Event()
            thread = threading.Thread(target=self._run, args=(study, cancel), name=f"study-{study.id}", daemon=True)
            self._running[study.id] = (thread, cancel)
        from finegrain import __version__

        self.store.create_study(study.id, spec.name, study.record(), len(study.episodes), __version__)
        thread.start()
        return study.id

    def _run(self, study: ResolvedStudy, cancel: threading.Event) -> None:
        def progress(done: int, total: int, row: dict | None) -> None:
            self._progress[study.id] = (done, total)
        try:
            run_study(study, self.store, workers=self.workers, progress=progress, cancel=cancel)
        except Exception:  # recorded as the study's status "failed" with its error
            pass

    def cancel(self, study_id: str) -> bool:
        """Stop the study after the episodes under way; False when it is not running here."""
        full = self.store.study(study_id)["id"]
        with self._lock:
            entry = self._running.get(full)
        if entry is None or not entry[0].is_alive():
            return False
        entry[1].set()
        return True

    def status(self, study_id: str) -> dict[str, Any]:
        data = study_json(self.store, study_id)
        with self._lock:
            entry = self._running.get(data["id"])
        data["running_here"] = entry is not None and entry[0].is_alive()
        return data

    def wait(self, study_id: str, timeout: float | None = None) -> bool:
        """Wait for the study's thread to end; True when it has."""
        full = self.store.study(study_id)["id"]
        with self._lock:
            entry = self._running.get(full)
        if entry is None:
            return True
        entry[0].join(timeout)
        return not entry[0].is_alive()

    def close(self, timeout: float = 30.0) -> None:
        """Cancel every study running here and wait for them (the rows written stay)."""
        with self._lock:
            entries = list(self._running.values())
        for _, cancel in entries:
            cancel.set()
        for thread, _ in entries:
            thread.join(timeout)
