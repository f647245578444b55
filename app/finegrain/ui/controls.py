"""Controls shared by all browsers: the run (play, pause, step, reset, speed, arbitration), one switch per
behavior, and the network's undo, redo and template buttons.

The shown values follow the runtime's snapshot: a change made from another
browser or the REST API appears in every page, and the page's own update of a
field (an event without a client) is not sent back as a command.
"""

from __future__ import annotations

from typing import Any

import viser

from finegrain.runtime import Runtime, Snapshot, edits

from .commands import send
from .text import plain


class RunControls:
    """The "Run" folder: play, pause, step; reset with a seed, scenario and difficulty; speed; arbitration."""

    def __init__(self, gui: viser.GuiApi, runtime: Runtime):
        self.runtime = runtime
        snap, choices = runtime.snapshot(), runtime.choices()
        with gui.add_folder("Run"):
            play, pause, step = (gui.add_button(label) for label in ("Play", "Pause", "Step"))
            play.on_click(lambda _: runtime.play())
            pause.on_click(lambda _: runtime.pause())
            step.on_click(lambda _: self.step())
            self.seed = gui.add_number("Seed", initial_value=snap.seed, min=0, step=1)
            self.scenario = gui.add_dropdown("Scenario", choices.scenarios, initial_value=snap.scenario)
            self.difficulty = gui.add_dropdown("Difficulty", choices.difficulties, initial_value=snap.difficulty)
            gui.add_button("Reset").on_click(lambda event: send(event.client, self.reset))
            low, high = choices.speed_factor_range
            self.speed = gui.add_slider("Speed factor", min=low, max=high, step=0.1, initial_value=snap.speed_factor)
            self.speed.on_update(lambda event: send(event.client, self.set_speed))
            self.arbitration = gui.add_dropdown("Arbitration", choices.arbitrations, initial_value=snap.arbitration)
            self.arbitration.on_update(lambda event: send(event.client, self.set_arbitration))
        self._fields: dict[str, Any] = {"seed": self.seed, "scenario": self.scenario, "difficulty": self.difficulty,
                        "speed_factor": self.speed, "arbitration": self.arbitration}
        self._shown: dict = {}  # field name -> the runtime's value last shown

    def step(self) -> None:
        self.runtime.single_step()

    def reset(self) -> None:
        self.runtime.reset(seed=int(self.seed.value), scenario=self.scenario.value, difficulty=self.difficulty.value)

    def set_speed(self) -> None:
        self.runtime.settings(speed_factor=float(self.speed.value))

    def set_arbitration(self) -> None:
        self.runtime.settings(arbitration=self.arbitration.value)

    def draw(self, snap: Snapshot) -> None:
        """Show the runtime's run settings when they change (from any browser or the REST API)."""
        for name, field in self._fields.items():
            value = getattr(snap, name)
            if self._shown.get(name) != value:
                self._shown[name] = value
                field.value = value


class BehaviorSwitches:
    """One checkbox per behavior (its level of competence on or off, live), in their own folder."""

    def __init__(self, gui: viser.GuiApi, runtime: Runtime):
        self.gui, self.runtime = gui, runtime
        self._folder = gui.add_folder("Behaviors (levels of competence)")
        self._boxes: dict[str, viser.GuiCheckboxHandle] = {}
        self._shown: tuple | None = None  # (behavior id, enabled) of the boxes shown

    def set_enabled(self, behavior_id: str, enabled: bool) -> None:
        self.runtime.apply(edits.SetEnabled(behavior=behavior_id, enabled=enabled))

    def draw(self, snap: Snapshot) -> None:
        """Rebuild the boxes when the set of behaviors or any of their switches changed."""
        key = tuple((b.id, b.enabled) for b in snap.network.behaviors)
        if key == self._shown:
            return
        self._shown = key
        for box in self._boxes.values():
            box.remove()
        self._boxes = {}
        with self._folder:
            for b in snap.network.behaviors:
                box = self.gui.add_checkbox(f"{b.label or b.id} (level {b.level})", initial_value=b.enabled)
                box.on_update(self._on_switch(b.id, box))
                self._boxes[b.id] = box

    def _on_switch(self, behavior_id: str, box: viser.GuiCheckboxHandle):
        return lambda event: send(event.client, lambda: self.set_enabled(behavior_id, bool(box.value)))


class EditControls:
    """Undo, redo, and a behavior added from its template (PURSUE GOAL, with the network's own headings)."""

    def __init__(self, gui: viser.GuiApi, runtime: Runtime):
        self.runtime = runtime
        gui.add_button("Undo").on_click(lambda event: send(event.client, runtime.undo))
        gui.add_button("Redo").on_click(lambda event: send(event.client, runtime.redo))
        self.template = gui.add_button("Add PURSUE GOAL", hint="the template, with the network's own headings")
        self.template.on_click(lambda event: send(event.client, self.add_pursue_goal, "add PURSUE GOAL"))
        self.escape = gui.add_button("Add ESCAPE", hint="level 3: out of cul-de-sacs (needs PURSUE GOAL)")
        self.escape.on_click(lambda event: send(event.client, self.add_escape, "add ESCAPE"))
        self._history = gui.add_markdown("*no edits yet*")
        self._shown: tuple | None = None

    @property
    def history_text(self) -> str:
        return self._history.content

    def draw(self, snap: Snapshot) -> None:
        """The last few changes beside Undo and Redo: what undo and redo would do. The template's button is off
        while the network has that behavior."""
        present = {b.id for b in snap.network.behaviors}
        for button, behavior in ((self.template, "pursue_goal"), (self.escape, "escape")):
            if button.disabled != (behavior in present):
                button.disabled = behavior in present
        key = (snap.recent_changes, snap.next_redo)
        if key == self._shown:
            return
        self._shown = key
        lines = [f"{'undo' if k == 0 else 'then'}: {plain(text)}" for k, text in enumerate(snap.recent_changes)]
        if snap.next_redo:
            lines.insert(0, f"redo: {plain(snap.next_redo)}")
        self._history.content = "  \n".join(lines) if lines else "*no edits yet*"

    def add_pursue_goal(self) -> None:
        self.runtime.apply(edits.AddBehavior(template="pursue_goal"))

    def add_escape(self) -> None:
        self.runtime.apply(edits.AddBehavior(template="escape"))
