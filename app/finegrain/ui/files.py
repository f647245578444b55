"""Network files from the shared panel: export (a download), save under the server's networks folder, import a
network, add a behavior from a fragment file; and the offer to keep or discard edits the server resumed.

Save proposes ``my-NAME.json`` (never a shipped network's name) and asks
that browser before it replaces an existing file. An upload is read only up
to the server's body limit; a file that does not validate is refused with
its paths (one notification), and the running network stays as it was; an
accepted one is confirmed.
"""

from __future__ import annotations

from typing import Any

import viser

from finegrain.model import Network, NetworkError, Problem, dump_network, parse_json
from finegrain.runtime import Runtime, edits

from .commands import notify_refused, send
from .text import plain


def default_save_name(net: Network) -> str:
    """The name Save proposes: ``my-NAME.json``, never the name of a network the project ships."""
    stem = "".join(c if c.isalnum() or c in "-_" else "-" for c in (net.name or "network")).strip("-") or "network"
    return f"my-{stem}.json"


class ResumeOffer:
    """When ``serve`` resumed from its autosave: says so at the top of the panel, with Keep and Discard (back to
    the network the server was started with: one undoable change)."""

    def __init__(self, gui: viser.GuiApi, runtime: Runtime, note: str, original: Network):
        self.runtime, self.original = runtime, original
        with gui.add_folder("Resumed from the autosave") as self._folder:
            gui.add_markdown(plain(note))
            keep, discard = gui.add_button("Keep these edits"), gui.add_button("Discard them", color="red")
        keep.on_click(lambda event: self._folder.remove() if event.client is not None else None)
        discard.on_click(lambda event: send(event.client, self.discard, "discard the autosaved edits"))

    def discard(self) -> None:
        self.runtime.apply(edits.ReplaceNetwork(network=self.original))
        self._folder.remove()


class Files:
    """The export, save, import and fragment controls (placed where they are built, in the shared panel)."""

    def __init__(self, gui: viser.GuiApi, runtime: Runtime, max_upload_bytes: int):
        self.runtime, self.max_upload_bytes = runtime, max_upload_bytes
        gui.add_button("Export network JSON").on_click(lambda event: self.export(event.client))
        save_name = gui.add_text("Save as", initial_value=default_save_name(runtime.snapshot().network),
                                 hint="a .json file name under the server's networks folder")
        gui.add_button("Save").on_click(lambda event: self.save_or_ask(event.client, save_name.value.strip()))
        upload = gui.add_upload_button("Import network JSON", mime_type="application/json")
        upload.on_upload(self._on_import)
        fragment = gui.add_upload_button("Add behavior from JSON", mime_type="application/json",
                                         hint="a finegrain.fragment file, e.g. networks/behaviors/pursue_goal.json")
        fragment.on_upload(lambda event: self._on_upload(event, "added", self._read_fragment, self.add_fragment))

    def export(self, client: viser.ClientHandle | None) -> None:
        """The running network as a download (equal to ``GET /api/network``)."""
        net, _ = self.runtime.network()
        if client is not None:
            client.send_file_download("network.json", dump_network(net).encode(), save_immediately=True)

    def exists(self, name: str) -> bool:
        """Whether ``name`` is a file in the networks folder already (False for a name the store refuses)."""
        store = self.runtime.store
        try:
            return store is not None and store.resolve(name).exists()
        except ValueError:
            return False

    def save_or_ask(self, client: viser.ClientHandle | None, name: str) -> None:
        """Save, or first ask ``client`` whether to replace the file that is there."""
        if client is None:
            return
        if not self.exists(name):
            self.save(client, name)
            return
        with client.gui.add_modal(f"Replace {name}?") as modal:
            client.gui.add_markdown(f"**{plain(name)}** exists in the networks folder. Replace it with the running "
                                    "network? (The old file is kept as a .bak.)")
            replace, cancel = client.gui.add_button("Replace", color="red"), client.gui.add_button("Cancel")
        def replace_it(_event) -> None:
            modal.close()
            self.save(client, name)
        replace.on_click(replace_it)
        cancel.on_click(lambda _: modal.close())

    def save(self, client: viser.ClientHandle | None, name: str) -> None:
        try:
            saved = self.runtime.save(name)
        except (ValueError, OSError) as exc:  # a bad name, saving off, a full disk: the old file is intact
            notify_refused(client, f"save to {name!r}", exc)
            return
        if client is not None:
            client.add_notification(title=f"saved {saved['path']}", body=f"revision {saved['revision']}",
                                    color="green", auto_close_seconds=4.0)

    def add_fragment(self, fragment: dict[str, Any]) -> None:
        self.runtime.apply(edits.AddBehavior(fragment=edits.FragmentObjects.model_validate(fragment)))

    @staticmethod
    def _read_fragment(content: bytes) -> dict[str, Any]:
        data = parse_json(content, what="fragment")
        if not isinstance(data, dict):
            raise NetworkError([Problem("", "a fragment must be a JSON object")])
        return {k: v for k, v in data.items() if k not in ("format", "version")}

    def _on_import(self, event) -> None:
        """An uploaded network file replaces the running network; the message says how long that took."""
        self._on_upload(event, "imported", lambda content: self.runtime.import_network(content).message() + "; ")

    def _on_upload(self, event, done: str, read, apply=None) -> None:
        """Read an uploaded file with ``read`` and hand what it holds to ``apply`` (without one, ``read`` does
        all, and what it returns starts the message); refusals go to its browser."""
        upload = event.target.value
        if len(upload.content) > self.max_upload_bytes:
            notify_refused(event.client, f"{upload.name} was not read",
                           ValueError(f"it has {len(upload.content)} bytes; the limit is {self.max_upload_bytes}"))
            return
        try:
            said = read(upload.content)
            if apply is not None:
                apply(said)
                said = ""
        except (NetworkError, ValueError) as exc:
            notify_refused(event.client, f"{upload.name} was not {done}", exc)
            return
        if event.client is not None:
            event.client.add_notification(title=f"{upload.name} {done}", body=f"{said}one undoable change (Ctrl+Z)",
                                          color="green", auto_close_seconds=6.0)
