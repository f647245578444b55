"""The studies room of a live server: versions of the running network, studies run beside the live loop, and a
study's row loaded into the live runtime.

The REST API and the UI reach the ``StudyService`` and its ``Store`` through this part (the UI imports no
``finegrain.studies``). Checking a version out is an undoable change of the running network; replaying a row
loads exactly its episode (version, settings, seed) and runs it to the tick its failure began, paused there.
"""

from __future__ import annotations

import io
from typing import TYPE_CHECKING, Any

from finegrain.studies.compare import level_off
from finegrain.studies.report import ROW_FIELDS, row_json, study_json
from finegrain.studies.runner import settings_of
from finegrain.studies.service import StudyService
from finegrain.studies.spec import SpecError, StudySpec, parse_seeds, validate_spec
from finegrain.studies.store import ROW_COLUMNS, NotInStore, Store, StoreError, StoreReadOnly
from finegrain.studies.versions import SHORT, diff

from .edits import ReplaceNetwork

if TYPE_CHECKING:
    from .runtime import Runtime

__all__ = ["ROW_COLUMNS", "ROW_FIELDS", "LiveStudies", "NotInStore", "StoreError", "StoreReadOnly", "StudySpec"]

AGAINST_ARBITRATION = "arbitration"  # the running network under the other arbitration


class LiveStudies:
    """Versions and studies of one live server, over its ``StudyService`` (and that service's store)."""

    def __init__(self, runtime: Runtime, service: StudyService):
        self.runtime, self.service = runtime, service
        self.head: str | None = None  # the version last stored or checked out here: a new version's parent

    @property
    def store(self) -> Store:
        return self.service.store

    # --- versions -------------------------------------------------------------------------------

    def versions(self) -> list[dict[str, Any]]:
        """Every version, newest first."""
        return [v.as_dict() for v in self.store.versions()]

    def version(self, ref: str) -> dict[str, Any]:
        return self.store.version(ref).as_dict()

    def add_version(self, message: str, name: str | None = None) -> dict[str, Any]:
        """Store the running network as a version (the same network is the same version); it becomes the head."""
        net, _ = self.runtime.network()
        v = self.store.add_version(net, message=message, parent=self.head, name=name)
        self.head = v.id
        return v.as_dict()

    def checkout(self, ref: str) -> int:
        """Run version ``ref`` from now on: one undoable change of the running network; the new revision."""
        vid = self.store.resolve(ref)
        revision = self.runtime.apply(ReplaceNetwork(network=self.store.network(vid)))
        self.head = vid
        return revision

    def name_version(self, ref: str, name: str) -> dict[str, Any]:
        return self.store.name_version(ref, name).as_dict()

    def diff(self, a: str, b: str) -> dict[str, Any]:
        """What turns version ``a`` into ``b``: ``NetworkDiff.as_dict`` with the ids and one line a difference."""
        va, vb = self.store.resolve(a), self.store.resolve(b)
        d = diff(self.store.network(va), self.store.network(vb))
        return {"a": va, "b": vb, **d.as_dict(), "lines": d.lines()}

    # --- studies --------------------------------------------------------------------------------

    def start(self, spec: StudySpec) -> str:
        """Start (or resume) the study of ``spec``; its id (``SpecError`` or ``StoreError`` before anything ran).
        Its networks are versions of the database, or files under the service's folder (the networks folder)."""
        base = self.service.base
        for i, ref in enumerate(spec.networks):
            if ref.endswith(".json") or "/" in ref or "\\" in ref:
                if base is None or not (base / ref).resolve().is_relative_to(base.resolve()):
                    raise SpecError([(f"networks[{i}]", f"{ref!r}: a network file must be under the networks "
                                                        f"folder ({base})")])
                continue
            try:
                self.store.resolve(ref)
            except StoreError as exc:
                raise SpecError([(f"networks[{i}]", str(exc))]) from None
        return self.service.start(spec)

    def against_choices(self) -> list[tuple[str, str]]:
        """What the running network can be studied against: (value for ``start_against``, label)."""
        net, _ = self.runtime.network()
        other = "priority" if self.runtime.snapshot().arbitration == "fusion" else "fusion"
        out = [(AGAINST_ARBITRATION, f"the other arbitration ({other})")]
        out += [(f"level:{lv}", f"level {lv} off") for lv in sorted({b.level for b in net.behaviors})]
        for v in self.store.versions()[:20]:
            names = f" ({', '.join(v.names)})" if v.names else ""
            out.append((f"version:{v.id}", f"version {v.short}{names}: {v.message[:40]}"))
        return out

    def start_against(self, against: str, difficulty: str, seeds: str, scenario: str | None = None) -> str:
        """A study of the running network against ``against`` (``against_choices``: a version, the other
        arbitration, or a level of competence off) on ``seeds`` of ``difficulty``; its id."""
        net, _ = self.runtime.network()
        snap = self.runtime.snapshot()
        here = self.store.add_version(net, message="studied from the live server", parent=self.head)
        arbitrations = [snap.arbitration]
        if against == AGAINST_ARBITRATION:
            networks = [here.id]
            arbitrations = [snap.arbitration, "priority" if snap.arbitration == "fusion" else "fusion"]
            what = "the other arbitration"
        elif against.startswith("level:"):
            level = _level(against)
            off = self.store.add_version(level_off(net, level), message=f"level {level} off", parent=here.id)
            networks, what = [here.id, off.id], f"level {level} off"
        elif against.startswith("version:"):
            other = self.store.resolve(against.removeprefix("version:"))
            networks, what = [here.id, other], f"version {other[:SHORT]}"
        else:
            raise ValueError(f"against: {against!r} is not one of {', '.join(v for v, _ in self.against_choices())}")
        try:
            parse_seeds(seeds)
        except ValueError as exc:
            raise ValueError(f"seeds: {exc}") from None
        spec = validate_spec({"name": f"live {here.short} against {what}, {difficulty}, seeds {seeds}",
                              "networks": networks, "arbitrations": arbitrations,
                              "scenarios": [scenario or snap.scenario], "difficulties": [difficulty],
                              "seeds": seeds})
        return self.start(spec)

    def status(self, study_id: str) -> dict[str, Any]:
        """``{"id", "name", "status", "done", "total", "error", "cells", "paired", "running_here"}``."""
        return self.service.status(study_id)

    def progress(self, study_id: str) -> dict[str, Any]:
        """The study's record without its summary (cheap: for a progress bar)."""
        rec = self.store.study(study_id)
        return {k: rec[k] for k in ("id", "name", "status", "done", "total", "error")}

    def studies(self) -> list[dict[str, Any]]:
        return self.store.studies()

    def rows(self, study_id: str, end: str | None = None, order: str = "row", descending: bool = False,
             offset: int = 0, limit: int | None = None) -> list[dict[str, Any]]:
        """A page of the study's rows (``row_json``), filtered by end reason and sorted by any row column."""
        full = self.store.study(study_id)["id"]
        return [row_json(r) for r in self.store.rows(full, end, order, descending, offset, limit)]

    def count_rows(self, study_id: str, end: str | None = None) -> int:
        return self.store.count_rows(self.store.study(study_id)["id"], end)

    def cancel(self, study_id: str) -> bool:
        return self.service.cancel(study_id)

    def plot_png(self, study_id: str) -> bytes:
        """The study's plot (success with its interval and median time per cell) as PNG bytes."""
        from finegrain.studies.plot import figure

        data = study_json(self.store, study_id)
        fig = figure({"cells": data["cells"]}, f"study {data['id']}: {data['name']}")
        out = io.BytesIO()
        fig.savefig(out, format="png", dpi=60)
        return out.getvalue()

    def replay(self, study_id: str, row: int) -> dict[str, Any]:
        """Load row ``row`` of the study into the live runtime: its version (an undoable change), its settings and
        seed, run to the tick its failure began (a reached episode: its start) and paused there."""
        full = self.store.study(study_id)["id"]
        r = self.store.row(full, row)
        if r.get("error"):
            raise ValueError(f"study {full[:SHORT]} row {row}: the episode failed ({r['error']}); nothing to replay")
        tick = r.get("failure_tick") or 0
        reached = self.runtime.load_episode(self.store.network(r["version"]), settings_of(r["settings"]),
                                            int(r["seed"]), tick)
        self.head = r["version"]
        self.runtime.mark("replay", f"study {full[:SHORT]} row {row}: seed {r['seed']}, to tick {tick}")
        return {"study": full, "row": row, "version": r["version"], "seed": r["seed"], "tick": reached,
                "failure_tick": r.get("failure_tick"), "revision": self.runtime.snapshot().revision}


def _level(against: str) -> int:
    try:
        return int(against.removeprefix("level:"))
    except ValueError:
        raise ValueError(f"against: {against!r}: a level is a whole number") from None
