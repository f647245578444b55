"""The episode's end, at the top of the shared panel: how it ended, and a "Run again" button.

A browser that opens the page after the episode ended (it starts with the
server) sees it at once; Play (or Space) after the end also runs again: the
runtime starts a new episode of the same seed.
"""

from __future__ import annotations

import viser

from finegrain.runtime import Runtime, Snapshot

from .commands import send


def ending(snap: Snapshot) -> str | None:
    """How the episode ended, in a sentence, or None while it runs."""
    m = snap.metrics
    end = m.get("end", "running")
    if end == "running":
        return None
    hits = m.get("collisions", 0)
    bumped = f", after {hits} collision{'s' if hits != 1 else ''}" if hits else ", no collision"
    at = f"{snap.time_s:.1f} s"
    text = {"goal": f"reached the goal at {at}", "stuck": f"stuck at {at} (it stopped moving)",
            "time": f"out of time at {at}"}.get(end, f"ended ({end}) at {at}")
    return f"**Episode over: {text}{bumped}.** Seed {snap.seed}, {snap.scenario}."


class EpisodeEnd:
    """The end-of-episode message and Run again (shown only once the episode is over)."""

    def __init__(self, gui: viser.GuiApi, runtime: Runtime):
        self.runtime = runtime
        self._message = gui.add_markdown("", visible=False)
        self._again = gui.add_button("Run again", color="green", visible=False,
                                     hint="a new episode of the same seed, playing")
        self._again.on_click(lambda event: send(event.client, self.run_again, "run again"))
        self._shown: str | None = None

    def run_again(self) -> None:
        self.runtime.reset()
        self.runtime.play()

    def draw(self, snap: Snapshot) -> None:
        text = ending(snap)
        if text == self._shown:
            return
        self._shown = text
        self._message.content = text or ""
        self._message.visible = self._again.visible = text is not None
