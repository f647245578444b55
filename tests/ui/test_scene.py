"""``LiveView`` on a real viser server and a real runtime, seen by websocket clients speaking viser's protocol
(as the page's own script does)."""

from __future__ import annotations

import ast
import asyncio
import contextlib
import io
import time
from pathlib import Path

import pytest
import viser
import zstandard

from finegrain.bench.clients import free_port, viser_browser, viser_messages
from finegrain.model import Link, Unit, load_network
from finegrain.resources import default_network
from finegrain.runtime import Runtime, edits
from finegrain.ui.scene import LiveView
from tests.waiting import until

UI = Path(__file__).resolve().parents[2] / "app" / "finegrain" / "ui"

# The shared panel as users know it: (kind of element, label), top to bottom (None: no label).
SHARED_PANEL = [
    ("Markdown", None), ("Button", "Run again"),  # the episode's end: hidden while it runs
    ("Folder", "Run"), ("Button", "Play"), ("Button", "Pause"), ("Button", "Step"), ("Number", "Seed"),
    ("Dropdown", "Scenario"), ("Dropdown", "Difficulty"), ("Button", "Reset"), ("Slider", "Speed factor"),
    ("Dropdown", "Arbitration"), ("Markdown", None), ("Html", None), ("Folder", "Legend"), ("Markdown", None),
    ("Folder", "Behaviors (levels of competence)"), ("Folder", "Edits"),
    ("Button", "Undo"), ("Button", "Redo"), ("Button", "Add PURSUE GOAL"), ("Button", "Add ESCAPE"),
    ("Markdown", None),
    ("Button", "Export network JSON"),
    ("Text", "Save as"), ("Button", "Save"), ("UploadButton", "Import network JSON"),
    ("UploadButton", "Add behavior from JSON"),
    ("Folder", "Timeline"), ("Markdown", None), ("Slider", "Tick"), ("Html", None), ("Slider", "Network step"),
    ("ButtonGroup", "Go"), ("Button", "Live"), ("Button", "Resume from here"),
    ("Checkbox", "Slow motion (network steps)"), ("Button", "Export recording CSV"),
    ("Button", "Export recording .npz"),
    ("Folder", "A/B"), ("Dropdown", "B is"), ("Number", "A/B seed"), ("Button", "Open A/B"),
    ("Button", "Go to the first difference"), ("Button", "Close A/B"), ("Markdown", None),
    ("Dropdown", "Branch"), ("Button", "A/B: now against this branch"), ("Markdown", None), ("Html", None),
    ("Folder", "Plot: chosen turn and speed"), ("Uplot", None),
    # explaining and experimenting
    ("Folder", "Decision"), ("Checkbox", "Show the decision fan"), ("Markdown", None), ("Folder", "Breakpoints"),
    ("Button", "Break when the turn changes"), ("Button", "Break on a collision"), ("Slider", "Stood still for (s)"),
    ("Button", "Break when stopped"), ("Dropdown", "Behavior"), ("Button", "Break when its votes flip the winner"),
    ("Button", "Remove all breakpoints"), ("Markdown", None), ("Folder", "Faults"),
    ("Text", "Dead rays, blocked at 0 m"), ("Text", "Dead rays, clear"), ("Text", "Stuck rays"),
    ("Slider", "Range noise (m)"), ("Slider", "VMT dropout"), ("Slider", "VMT delay (ticks)"),
    ("Slider", "Turn rate scale"), ("Slider", "Turn bias (deg/s)"), ("Slider", "Speed scale"),
    ("Button", "Apply faults"), ("Button", "Clear faults"),
    ("Folder", "Versions"), ("Markdown", None), ("Folder", "Studies"), ("Markdown", None),  # no database here
]
LEGEND_AT = 15  # the legend's markdown, near the top
PER_BROWSER_FOLDERS = ["Link", "Selected unit", "Add unit", "Edit selected unit", "Add group", "Add link"]


@pytest.fixture
def live():
    runtime = Runtime(load_network(default_network()), playing=False).start()
    port = free_port()
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner
        server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    view = LiveView(server, runtime).start()
    yield view, port
    view.stop()
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()
    runtime.stop()


async def _browse(port: int, seconds: float) -> list[dict]:
    """Everything one browser receives in its first ``seconds``."""
    got: list[dict] = []
    async with viser_browser(port) as ws:
        dctx = zstandard.ZstdDecompressor()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                data = await asyncio.wait_for(ws.recv(), 0.2)
            except asyncio.TimeoutError:
                continue
            assert isinstance(data, bytes)  # viser sends binary messages only
            got += viser_messages(data, dctx)
    return got


def test_the_panel_shows_what_users_know_with_the_runtimes_choices(live):
    view, port = live
    msgs = asyncio.run(_browse(port, 2.0))
    added = sorted((m for m in msgs if m["type"].startswith("Gui") and m["type"].endswith("Message")
                    and isinstance(m.get("props"), dict) and "order" in m["props"]), key=lambda m: m["props"]["order"])
    elements = [(m["type"][3:-len("Message")], m["props"].get("label")) for m in added]
    assert elements[:len(SHARED_PANEL)] == SHARED_PANEL
    behaviors = [label for kind, label in elements if kind == "Checkbox" and "(level" in label]
    assert behaviors == [f"{b.label or b.id} (level {b.level})" for b in view.runtime.snapshot().network.behaviors]
    assert [label for kind, label in elements[len(SHARED_PANEL):] if kind == "Folder"] == PER_BROWSER_FOLDERS
    choices = view.runtime.choices()
    options = {m["props"]["label"]: tuple(m["props"]["options"]) for m in added if m["type"] == "GuiDropdownMessage"}
    assert options["Scenario"] == choices.scenarios and options["Difficulty"] == choices.difficulties
    assert options["Arbitration"] == choices.arbitrations
    slider = next(m["props"] for m in added
                  if m["type"] == "GuiSliderMessage" and m["props"]["label"] == "Speed factor")
    assert (slider["min"], slider["max"]) == choices.speed_factor_range
    # The legend, near the top of the shared panel, follows the network: it names the paper network's tags.
    legend = added[LEGEND_AT]["props"]["_markdown"]
    assert "wta winner" in legend and all(tag in legend for tag in view.network.tag_names)


# viser warns when a browser that already left gets the panels its connect callback was building: expected here.
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_every_browsers_state_goes_when_it_leaves_even_at_once(live):
    view, port = live

    async def stay_then_leave(seconds: float) -> None:
        async with viser_browser(port):
            await asyncio.sleep(seconds)  # a browser that stays a while: time passes on purpose

    async def crowd() -> None:
        # Three that stay a while, six that leave as soon as they count as connected.
        await asyncio.gather(*(stay_then_leave(1.5) for _ in range(3)), *(stay_then_leave(0.0) for _ in range(6)))

    asyncio.run(crowd())
    assert until(lambda: view.client_state_count() == 0 and not view.server.get_clients())
    asyncio.run(_browse(port, 1.0))  # one more, after all that: its state is made and dropped too
    assert until(lambda: view.client_state_count() == 0)


def test_the_ui_imports_only_the_runtime_and_the_model():
    for path in sorted(UI.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
            for name in names:
                if name == "finegrain" or name.startswith("finegrain."):
                    assert name.split(".")[1] in ("runtime", "model", "ui"), f"{path.name} imports {name}"


def test_the_last_changes_are_shown_beside_undo_and_redo(live):
    view, port = live
    view.runtime.apply([edits.AddUnit(unit=Unit(id="probe")),
                        edits.AddLink(link=Link(source="probe", target="speed", weight=-0.5))])
    view.runtime.apply(edits.SetEnabled(behavior="pursue_goal", enabled=False))
    view.runtime.undo()
    view.draw(view.runtime.snapshot())
    shown = view.edit_controls.history_text
    assert shown.splitlines()[0].startswith("redo: disable behavior pursue")
    assert "undo: add compute unit probe; add link probe \\-\\> speed \\(\\-0\\.5\\)" in shown


def test_the_escape_button_adds_level_3_to_the_running_network(live):
    view, _port = live
    view.edit_controls.add_escape()
    net, _revision = view.runtime.network()
    assert {b.id: b.level for b in net.behaviors}["escape"] == 3
    assert {u.id for u in net.group_units("stall")} == {"stall"}
