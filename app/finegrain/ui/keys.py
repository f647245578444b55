"""Keyboard shortcuts and the command palette (viser's ``add_command``), for every browser.

Each command is registered once for all browsers (``server.gui``) and runs
for the browser that pressed it. ``KEYS`` is the one list: it registers the
commands and writes the help panel's table, so the two never disagree.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import viser

from .commands import send


@dataclass(frozen=True)
class Key:
    action: str  # the name of the action (a key of the actions mapping)
    label: str
    hotkey: str
    modifier: str | None = None
    description: str = ""

    def shown(self) -> str:
        """How the key reads in the help: ``Ctrl+Shift+Z``."""
        key = {"space": "Space", "escape": "Esc", "delete": "Delete", "backspace": "Backspace"}.get(self.hotkey,
                                                                                                      self.hotkey)
        mods = {"cmd/ctrl": "Ctrl", "cmd/ctrl+shift": "Ctrl+Shift", "shift": "Shift"}.get(self.modifier or "", "")
        return f"{mods}+{key}" if mods else key


KEYS: tuple[Key, ...] = (
    Key("undo", "Undo", "Z", "cmd/ctrl", "undo the last change of the network"),
    Key("redo", "Redo", "Z", "cmd/ctrl+shift", "redo what was undone"),
    Key("redo", "Redo (Ctrl+Y)", "Y", "cmd/ctrl", "redo what was undone"),
    Key("play_pause", "Play / pause", "space", None, "play or pause the run (after the end: run again)"),
    Key("step", "Step", "S", None, "pause and run one control tick"),
    Key("top_view", "Top view", "T", None, "back to the 2D view from above, fitted to the window"),
    Key("link_mode", "Link mode", "L", None, "click the source unit, then the target, to link them"),
    Key("delete", "Delete selection", "delete", None, "delete the selected link, or the selected unit"),
    Key("delete", "Delete selection (Backspace)", "backspace", None, "delete the selected link, or unit"),
    Key("escape", "Cancel / deselect", "escape", None, "cancel a pending link end, else clear the selection"),
    Key("help", "Help", "H", None, "open the help tab"),
)


def _trigger(action: Callable[[viser.ClientHandle | None], object], label: str) -> Callable[[Any], None]:
    """What a key does: ``action`` for the browser that pressed it, a refusal shown to that browser."""
    def on_trigger(event: Any) -> None:
        send(event.client, lambda: action(event.client), label.lower())
    return on_trigger


def register(gui: viser.GuiApi, actions: dict[str, Callable[[viser.ClientHandle | None], object]]) -> list:
    """Add every command of ``KEYS`` to the palette with its hotkey; each runs ``actions[key.action](client)``."""
    handles = []
    for key in KEYS:
        handle = gui.add_command(key.label, description=key.description, hotkey=key.hotkey,  # type: ignore[arg-type]
                                 modifier=key.modifier)  # type: ignore[arg-type]
        action = actions[key.action]
        handle.on_trigger(_trigger(action, key.label))
        handles.append(handle)
    return handles


def help_table() -> str:
    """The keys as a markdown table (one row per action)."""
    rows: dict[str, list[str]] = {}
    text: dict[str, str] = {}
    for key in KEYS:
        rows.setdefault(key.action, []).append(key.shown())
        text.setdefault(key.action, key.description)
    return "| key | does |\n| --- | --- |\n" + "\n".join(f"| {' or '.join(k)} | {text[a]} |" for a, k in rows.items())
