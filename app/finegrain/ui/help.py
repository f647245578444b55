"""Orientation: the legend (near the top of the shared panel, collapsible), the help tab ("what am I looking
at", the keys) and a five-step first-run tour that can be dismissed and reopened.

The tour shows once per browser: its dismissal is kept in that browser's
local storage (viser's ``client.local_storage``).
"""

from __future__ import annotations

import threading
from typing import Any

import viser

from .keys import help_table

TOUR_SEEN = "finegrain.tour_dismissed"

HELP = """**What am I looking at**

Left: the **field** seen from above. The blue box is the vehicle, red the goal; dark obstacles are known to
the planner, orange ones only the vehicle's sensor sees. The fan is the last VMT (each trajectory green to
its safe length, red where blocked); the black arrow is the chosen heading, longer when faster.

Right: the **network**. Each circle is a **unit**; its size is |output|: a filled blue disc when positive,
a red ring when negative. A row is a **group** (its label on the left). Place-coded rows have one unit per
heading: the degrees are under the columns, left turns (+) on the left. Lines are **links** (green
excitatory, red inhibitory, fainter when weaker, purple back links). Colored dots are **tags** in flight
(which input group's news is travelling). A gold base marks the winner of a `wta` group (the vote); a
purple base a gated unit (it updates only when its `update_on` tags arrive).

**Levels of competence** are the behaviors (the checkboxes): each adds its groups to the vote, and can be
switched off live.

**Editing:** click a unit to inspect it; drag it to move it; Shift-drag from a unit to another to link
them (or use link mode); click near a link to change its weight or delete it; click the ground, then
*Add unit* (Edit tab). Every change is one undoable edit.
"""

TOUR = (
    ("The field", "Left of the view: the vehicle (blue) drives to the goal (red) around obstacles. Press "
                  "**Space** to play or pause; **T** brings back this top view."),
    ("The network", "Right of the field: one circle per unit, its size the unit's output (filled blue +, red "
                    "ring -). Rows are groups; the degrees under the columns are headings, left turns on the left."),
    ("Inspect", "Click a unit: it is ringed in cyan and this panel's *Selection* tab shows its functions, "
                "its links and a plot of its history."),
    ("Wire", "Shift-drag from one unit to another to add a link. Click near a link to set its weight (slider, "
             "or type any number such as -0.6) or delete it."),
    ("Undo and save", "**Ctrl+Z** undoes, **Ctrl+Shift+Z** redoes. Save writes a file under the server's "
                      "networks folder (it asks before replacing one). The Help tab lists every key."),
)

# viser's upload button says "File uploaded successfully" for every upload, even one the server then refused;
# its notification is the only one with a check icon: hidden, and the server tells what happened instead.
STYLE = """<style>
.mantine-Notification-root:has(.mantine-Notification-icon .tabler-icon-check) { display: none; }
</style>"""


class Legend:
    """The legend's folder near the top of the shared panel; its text follows the network (``content``)."""

    def __init__(self, gui: viser.GuiApi):
        gui.add_html(STYLE)
        with gui.add_folder("Legend", expand_by_default=True):
            self._markdown = gui.add_markdown("")

    @property
    def content(self) -> str:
        return self._markdown.content

    @content.setter
    def content(self, text: str) -> None:
        self._markdown.content = text


class ClientHelp:
    """One browser's help tab and tour."""

    def __init__(self, client: viser.ClientHandle):
        self.client = client
        self._tour: Any = None  # the tour's floating window (viser's panel handle) while it is open
        self._step = 0
        gui = client.gui
        gui.add_markdown(HELP)
        gui.add_markdown("**Keys** (also in the command palette)\n\n" + help_table())
        gui.add_button("Show the tour").on_click(lambda _: self.open_tour())

    def first_visit(self) -> None:
        """Open the tour unless this browser dismissed it before (asked off the connect thread)."""
        def ask() -> None:
            try:
                seen = self.client.local_storage.get_item(TOUR_SEEN, timeout=15.0)
            except TimeoutError:  # a browser too busy to answer: the tour, as on a first visit
                seen = None
            except Exception:  # noqa: BLE001 -- a browser that left: nothing to show
                return
            if not seen:
                self.open_tour()
        threading.Thread(target=ask, name="finegrain-tour", daemon=True).start()

    def open_tour(self) -> None:
        """The tour in a small floating window at the bottom left of the view (it covers none of the panels)."""
        if self._tour is not None:
            return
        self._step = 0
        gui = self.client.gui
        self._tour = gui.add_panel()
        with self._tour.add_tab("Tour"):
            self._text = gui.add_markdown(self._step_text())
            back, nxt = gui.add_button("Back"), gui.add_button("Next")
            close = gui.add_button("Close the tour", color="gray")
        self._tour.float(x=12, y=-12, width=300)
        back.on_click(lambda _: self._go(-1))
        nxt.on_click(lambda _: self._go(+1))
        close.on_click(lambda _: self.dismiss())

    def _step_text(self) -> str:
        title, text = TOUR[self._step]
        return f"**Tour {self._step + 1}/{len(TOUR)}: {title}**\n\n{text}"

    def _go(self, delta: int) -> None:
        if self._step + delta >= len(TOUR):
            self.dismiss()
            return
        self._step = max(0, self._step + delta)
        self._text.content = self._step_text()

    def dismiss(self) -> None:
        """Close the tour; this browser does not get it again (the Help tab's button reopens it)."""
        if self._tour is not None:
            self._tour.remove()
            self._tour = None
        self.client.local_storage.set_item(TOUR_SEEN, "1")
