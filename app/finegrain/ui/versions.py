"""The Versions folder of the shared panel: store the running network as a version, check any version out (one
undoable change), name it, and diff two versions."""

from __future__ import annotations

import time
from datetime import datetime

import viser

from finegrain.runtime import LiveStudies, Runtime

from .studies import guarded
from .text import plain

LISTED = 6  # versions listed in the folder (the dropdowns hold them all)
DIFF_LINES = 20
REFRESH_S = 2.0  # the list follows versions stored elsewhere (REST, the command line)


class VersionsPanel:
    """The "Versions" folder: a list of the latest, a message to store the running network with, and a chosen
    version to check out, name or diff with another."""

    def __init__(self, gui: viser.GuiApi, runtime: Runtime):
        self.studies: LiveStudies | None = runtime.studies
        self._listed: tuple = ()
        self._at = 0.0
        with gui.add_folder("Versions", expand_by_default=False):
            if self.studies is None:
                gui.add_markdown("*this server keeps no database: no versions*")
                return
            self.list_md = gui.add_markdown("")
            self.message = gui.add_text("Message", initial_value="", hint="what this version is")
            self.store_button = gui.add_button("Store the running network")
            self.version = gui.add_dropdown("Version", options=("(none yet)",))
            self.name = gui.add_text("Name", initial_value="", hint="1-100 characters, no slashes")
            self.actions = gui.add_button_group("Do", ("Check out", "Name it"))
            self.other = gui.add_dropdown("Diff with", options=("(none yet)",))
            self.diff_button = gui.add_button("Diff")
            self.diff_md = gui.add_markdown("")
        self.store_button.on_click(lambda e: guarded(e.client, self.store, "store version"))
        self.actions.on_click(lambda e: guarded(e.client, self.checkout if self.actions.value == "Check out"
                                                else self.name_it, str(self.actions.value).lower()))
        self.diff_button.on_click(lambda e: guarded(e.client, self.diff, "diff"))
        self.refresh(force=True)

    @staticmethod
    def _id_of(option: str) -> str:
        return option.split(" ", 1)[0]

    def store(self) -> str:
        assert self.studies is not None
        v = self.studies.add_version(str(self.message.value).strip() or "stored from the UI")
        self.refresh(force=True)
        self.version.value = next(  # type: ignore[misc]  # viser: setter hidden from mypy
            o for o in self.version.options if o.startswith(v["short"]))
        return v["id"]

    def checkout(self) -> int:
        assert self.studies is not None
        return self.studies.checkout(self._id_of(str(self.version.value)))

    def name_it(self) -> None:
        assert self.studies is not None
        self.studies.name_version(self._id_of(str(self.version.value)), str(self.name.value).strip())
        self.refresh(force=True)

    def diff(self) -> list[str]:
        assert self.studies is not None
        d = self.studies.diff(self._id_of(str(self.version.value)), self._id_of(str(self.other.value)))
        lines = d["lines"]
        shown = "\n".join(f"- `{plain(line)}`" for line in lines[:DIFF_LINES])
        more = f"\n\n(and {len(lines) - DIFF_LINES} more)" if len(lines) > DIFF_LINES else ""
        self.diff_md.content = f"**{d['a'][:12]} → {d['b'][:12]}**: " + (
            "the same network" if d["empty"] else f"{len(lines)} differences\n\n{shown}{more}")
        return lines

    def refresh(self, force: bool = False) -> None:
        """The list and the dropdowns, when the versions changed (checked every ``REFRESH_S``)."""
        if self.studies is None or (not force and time.monotonic() - self._at < REFRESH_S):
            return
        self._at = time.monotonic()
        versions = self.studies.versions()
        key = tuple((v["id"], tuple(v["names"])) for v in versions)
        if key == self._listed:
            return
        self._listed = key
        options = tuple(f"{v['short']} {' '.join(v['names'])} {v['message'][:30]}".strip() for v in versions)
        self.list_md.content = "\n".join(
            f"- **{v['short']}** {plain(', '.join(v['names']))} {plain(v['message'][:40])} "
            f"({datetime.fromtimestamp(v['created']).strftime('%H:%M')})" for v in versions[:LISTED]) \
            or "*no versions yet: store the running network*"
        for dropdown in (self.version, self.other):
            keep = dropdown.value
            dropdown.options = options or ("(none yet)",)
            if keep in dropdown.options:
                dropdown.value = keep  # type: ignore[misc]  # viser: setter hidden from mypy
