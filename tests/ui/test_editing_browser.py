"""Editing as people expect, in a real headless browser (Debian chromium, Playwright) against a real `serve`:
the 2D view comes back, the panels cover no unit, links are wired by dragging or in link mode, a typed -0.6
is -0.6, the keys work, a finished episode says so and runs again, nothing is lost."""

from __future__ import annotations

import json
import signal
import subprocess
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from tests.waiting import until

from .browser_server import ARGS, ARTIFACTS, CHROMIUM, SAVES, _network, _serve, _state
from .test_browser import _field

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="no Debian chromium")]


def _post(api: int, path: str, body: dict | None = None, method: str = "POST") -> dict:
    req = urllib.request.Request(f"http://127.0.0.1:{api}{path}", method=method,
                                 data=json.dumps(body or {}).encode(), headers={"Content-Type": "application/json"})
    return json.load(urllib.request.urlopen(req, timeout=10))


class Page:
    """One browser page on the UI, with the console's errors collected."""

    def __init__(self, pw, ui: int, width: int = 1280, height: int = 720):
        self.browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        self.page = self.browser.new_page(viewport={"width": width, "height": height})
        self.errors: list[str] = []
        self.page.on("console", self._console)
        self.page.goto(f"http://127.0.0.1:{ui}/")
        self.page.get_by_role("button", name="Pause").wait_for(timeout=60000)
        close = self.page.get_by_role("button", name="Close the tour")
        close.wait_for(timeout=20000)  # a first visit: the tour opens
        close.click()
        self.page.wait_for_timeout(1500)

    def _console(self, msg) -> None:
        # Chromium's note on viser's own wheel and touch listeners is not an error of the page's.
        if (msg.type == "error" or "GL_INVALID" in msg.text) and "inside passive event listener" not in msg.text:
            self.errors.append(msg.text)

    def canvas(self) -> dict:
        return self.page.locator("canvas[data-engine]").first.bounding_box()  # three.js's (uPlot's are canvases too)

    def screen(self, net: dict, unit_id: str, view=None) -> tuple[float, float]:
        """Where a unit is on the page, from the UI's own camera fit for this canvas."""
        xy = _world(net)[[u["id"] for u in net["units"]].index(unit_id)]
        return self.project(xy, view)

    def project(self, xy, view=None) -> tuple[float, float]:
        box = self.canvas()
        view = view or _view(box)
        px, py = view.project(xy, box["width"], box["height"])
        return box["x"] + px, box["y"] + py

    def shot(self, name: str):
        """The canvas as a grey-level array (and saved in test-artifacts)."""
        from PIL import Image

        path = ARTIFACTS / name
        self.page.screenshot(path=str(path), clip=self.canvas())
        return np.asarray(Image.open(path).convert("L"), dtype=np.float32)

    def settled_shot(self, name: str, timeout_s: float = 20.0):
        """``shot`` once two in a row, a second apart, are the same view: the labels' glyphs are drawn a few a
        frame after a page loads (seconds in software WebGL), so an early shot lacks some."""
        last = self.shot(name)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.page.wait_for_timeout(1000)
            now = self.shot(name)
            if _diff(now, last) < 0.05:
                return now
            last = now
        return last

    def key(self, combo: str) -> None:
        self.page.keyboard.press(combo)

    def close(self) -> None:
        self.browser.close()


def _world(net: dict) -> np.ndarray:
    from finegrain.model import parse_network
    from finegrain.ui.layout import layout

    return layout(parse_network(json.dumps(net)))


_START: dict = {}  # the network each server started with: the camera is fitted to it


def _view(box: dict):
    from finegrain.model import parse_network
    from finegrain.ui.camera import fitted_view
    from finegrain.ui.layout import FIELD_M

    return fitted_view((FIELD_M, FIELD_M), parse_network(json.dumps(_START["net"])), box["width"] / box["height"])


SERVE_ARGS = ("--scenario", "open", "--autosave-every", "0")  # the shared server's flags (tests/ui/conftest.py)


@pytest.fixture(scope="module")
def server(server):
    """The shared ``serve``, paused, with the network it started with kept (the camera is fitted to it)."""
    _post(server[0], "/api/sim/pause")
    _START["net"] = _network(server[0])
    return server


def _diff(a: np.ndarray, b: np.ndarray, block: int = 8) -> float:
    """Mean grey-level difference of two shots in blocks of ``block`` pixels: the same view drawn twice differs
    only in sub-pixel edges (viser changes its pixel ratio as it measures its frame rate), a moved view in whole
    blocks."""
    h, w = (min(a.shape[0], b.shape[0]) // block) * block, (min(a.shape[1], b.shape[1]) // block) * block
    blocks = lambda x: x[:h, :w].reshape(h // block, block, w // block, block).mean(axis=(1, 3))  # noqa: E731
    return float(np.mean(np.abs(blocks(a) - blocks(b))))


def test_top_view_and_reset_view_return_to_the_first_view(pw, server):
    api, ui = server
    p = Page(pw, ui)
    try:
        assert p.page.title() == "Finegrain"
        first = p.settled_shot("ui-first-view-1280.png")
        box = p.canvas()
        # A left drag on empty ground (above the network) tilts the view into 3D.
        x, y = box["x"] + box["width"] * 0.5, box["y"] + 30
        p.page.mouse.move(x, y)
        p.page.mouse.down()
        for k in range(12):
            p.page.mouse.move(x + 10 * k, y + 15 * k)
            p.page.wait_for_timeout(30)
        p.page.mouse.up()
        p.page.wait_for_timeout(1500)
        tilted = p.shot("ui-tilted.png")
        assert _diff(tilted, first) > 2.0, _diff(tilted, first)  # the view changed
        p.key("t")
        p.page.wait_for_timeout(2500)
        back = p.shot("ui-top-view-again.png")
        # The same view drawn again differs in sub-pixel edges, more the denser the network (0.55 for the paper
        # network's three levels with their labels); a moved view by 14 (the tilt above).
        assert _diff(back, first) < 1.0, (_diff(back, first), _diff(tilted, first))
        # Tilt again, then viser's own Reset View (in its settings): the same first view.
        p.page.mouse.move(x, y)
        p.page.mouse.down()
        for k in range(12):
            p.page.mouse.move(x - 10 * k, y + 15 * k)
            p.page.wait_for_timeout(30)
        p.page.mouse.up()
        p.page.wait_for_timeout(1000)
        p.page.locator("svg.tabler-icon-adjustments").first.click()
        p.page.get_by_role("button", name="Reset View").click()
        p.page.wait_for_timeout(2500)
        p.page.locator("svg.tabler-icon-adjustments, svg.tabler-icon-arrow-back").first.click()
        reset = p.shot("ui-reset-view.png")
        assert _diff(reset, first) < 1.0, _diff(reset, first)
        assert not p.errors, p.errors
    finally:
        p.close()


@pytest.mark.parametrize("size", [(1280, 720), (1920, 1080), (1280, 1024)])  # the last: a canvas taller than wide
def test_the_panels_cover_no_unit(pw, server, size):
    api, ui = server
    p = Page(pw, ui, *size)
    try:
        p.page.wait_for_timeout(1500)
        p.page.screenshot(path=str(ARTIFACTS / f"ui-{size[0]}x{size[1]}.png"))
        box = p.canvas()
        play = p.page.get_by_role("button", name="Play").bounding_box()
        tab = p.page.get_by_role("tab", name="Selection").bounding_box()
        assert play["x"] + play["width"] <= box["x"]  # the shared panel is left of the canvas
        assert box["x"] + box["width"] <= tab["x"]  # the browser's own panel right of it
        net = _network(api)
        for uid in [u["id"] for u in net["units"]]:
            x, y = p.screen(net, uid)
            left, top, right, bottom = box["x"], box["y"], box["x"] + box["width"], box["y"] + box["height"]
            assert left + 5 <= x <= right - 5 and top + 5 <= y <= bottom - 5, (uid, x, y, box)
        for corner in ((0, 0), (100, 100)):  # and the field
            x, y = p.project(corner)
            assert box["x"] <= x <= box["x"] + box["width"] and box["y"] <= y <= box["y"] + box["height"]
    finally:
        p.close()


def _drag(page, a, b, steps: int = 10) -> None:
    page.mouse.move(*a)
    page.mouse.down()
    for k in range(1, steps + 1):
        page.mouse.move(a[0] + (b[0] - a[0]) * k / steps, a[1] + (b[1] - a[1]) * k / steps)
        page.wait_for_timeout(40)
    page.mouse.up()


def _clickable_link(net: dict) -> tuple[tuple[str, str], np.ndarray]:
    """A link and a point on its line that is off every unit and clearly nearest to that link (world metres)."""
    from finegrain.model import parse_network
    from finegrain.ui.wiring import nearest_link

    model, world = parse_network(json.dumps(net)), _world(net)
    index = model.unit_index()
    best = None
    for k, lk in enumerate(model.links):
        for t in (0.3, 0.5, 0.7):
            xy = world[index[lk.source]] * (1 - t) + world[index[lk.target]] * t
            off = np.linalg.norm(world - xy, axis=1).min()
            if nearest_link(model, world, xy) == k and (best is None or off > best[0]):
                best = (off, (lk.source, lk.target), xy)
    assert best is not None and best[0] > 5.0
    return best[1], best[2]


def _links(api: int) -> set[tuple[str, str]]:
    return {(lk["source"], lk["target"]) for lk in _network(api)["links"]}


def test_wiring_by_shift_drag_and_in_link_mode_after_an_inspect_click(pw, server):
    api, ui = server
    p = Page(pw, ui)
    try:
        net = _network(api)
        assert ("movement", "speed") not in _links(api)
        p.page.keyboard.down("Shift")
        _drag(p.page, p.screen(net, "movement"), p.screen(net, "speed"))
        p.page.keyboard.up("Shift")
        until(lambda: ("movement", "speed") in _links(api))
        assert ("movement", "speed") in _links(api)
        p.page.get_by_text("movement → speed").wait_for(timeout=10000)  # the new link is selected
        # An inspect click first, then link mode: source, then target (the inspect click used up nothing).
        p.page.mouse.click(*p.screen(net, "obstacle.3"))
        p.page.get_by_text("obstacle.3 (input)").wait_for(timeout=10000)
        p.key("l")
        p.page.get_by_text("click the source unit").wait_for(timeout=10000)
        p.page.mouse.click(*p.screen(net, "speed"))
        p.page.get_by_text("from speed, click the target unit").wait_for(timeout=10000)
        p.page.mouse.click(*p.screen(net, "chosen_turn.2"))
        until(lambda: ("speed", "chosen_turn.2") in _links(api))
        assert ("speed", "chosen_turn.2") in _links(api) and ("obstacle.3", "speed") not in _links(api)
        # Esc cancels a pending end.
        p.page.mouse.click(*p.screen(net, "speed"))
        p.page.get_by_text("from speed, click the target unit").wait_for(timeout=10000)
        p.key("Escape")
        p.page.get_by_text("click the source unit").wait_for(timeout=10000)
        p.page.screenshot(path=str(ARTIFACTS / "ui-wired.png"))
        assert not p.errors, p.errors
    finally:
        p.close()


def test_a_selected_links_typed_weight_minus_0_6_is_stored_and_delete_removes_it(pw, server):
    api, ui = server
    p = Page(pw, ui)
    try:
        net = _network(api)
        end, at = _clickable_link(net)
        weight = lambda: next(lk["weight"] for lk in _network(api)["links"]  # noqa: E731
                              if (lk["source"], lk["target"]) == end)
        p.page.mouse.click(*p.project(at))
        p.page.get_by_text(f"{end[0]} → {end[1]}").wait_for(timeout=10000)
        typed = _field(p.page, "Weight (typed)")
        typed.fill("")
        typed.press_sequentially("-0.6", delay=60)  # as a user types it: "-", "-0", "-0.", "-0.6"
        until(lambda: weight() == -0.6)
        assert weight() == -0.6
        p.page.get_by_role("button", name="Delete link").click()
        until(lambda: end not in _links(api))
        assert end not in _links(api)
        p.key("Control+z")  # undo brings it back, weight and all
        until(lambda: end in _links(api))
        assert weight() == -0.6
        p.page.mouse.click(*p.project(at))  # selected again, the Delete key removes it too
        p.page.get_by_text(f"{end[0]} → {end[1]}").wait_for(timeout=10000)
        p.key("Delete")
        until(lambda: end not in _links(api))
        assert end not in _links(api)
        p.key("Control+z")
        until(lambda: end in _links(api))
        assert not p.errors, p.errors
    finally:
        p.close()


def test_ctrl_z_undoes_and_space_plays_and_pauses(pw, server):
    api, ui = server
    p = Page(pw, ui)
    try:
        before = _network(api)
        _post(api, "/api/units", {"id": "probe"})
        rev = _state(api)["revision"]
        p.key("Control+z")
        until(lambda: _state(api)["revision"] > rev)
        assert _network(api) == before
        p.key("Control+Shift+z")
        until(lambda: "probe" in [u["id"] for u in _network(api)["units"]])
        assert "probe" in [u["id"] for u in _network(api)["units"]]
        p.key("Control+z")
        until(lambda: _network(api) == before)
        assert not _state(api)["playing"]
        p.key(" ")
        until(lambda: _state(api)["playing"])
        assert _state(api)["playing"]
        p.page.get_by_text("(playing").first.wait_for(timeout=10000)  # the status line follows at once
        p.key(" ")
        until(lambda: not _state(api)["playing"])
        assert not _state(api)["playing"]
        p.page.get_by_text("(paused").first.wait_for(timeout=10000)
        assert not p.errors, p.errors
    finally:
        p.close()


def test_no_console_errors_during_an_edit_session(pw, server):
    """Unit and link edits, a move, an undo: no WebGL error (or any other) in the console."""
    api, ui = server
    p = Page(pw, ui)
    try:
        net = _network(api)
        p.page.mouse.click(*p.screen(net, "speed"))
        _post(api, "/api/units", {"id": "probe2", "position": [9.0, 6.0]})
        _post(api, "/api/links", {"source": "speed", "target": "probe2", "weight": -0.5})
        p.page.wait_for_timeout(1500)
        _drag(p.page, p.screen(_network(api), "probe2"), p.screen(_network(api), "movement"))
        p.page.wait_for_timeout(1500)
        _post(api, "/api/undo")
        p.page.wait_for_timeout(2000)
        assert not p.errors, p.errors
    finally:
        p.close()


def _stop(proc) -> str:
    proc.send_signal(signal.SIGTERM)
    try:
        return proc.communicate(timeout=15)[1]
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[1]


def test_a_finished_episode_says_how_it_ended_and_runs_again(pw):
    proc, api, ui = _serve("--scenario", "open", "--autosave-every", "0")
    try:
        _post(api, "/api/sim/settings", {"speed_factor": 10}, "PUT")
        until(lambda: _state(api)["metrics"]["end"] != "running", 90)
        state = _state(api)
        assert state["metrics"]["end"] == "goal" and not state["playing"]
        p = Page(pw, ui)  # a browser that opens the page after the end
        try:
            p.page.get_by_text("Episode over: reached the goal at").wait_for(timeout=10000)
            p.page.screenshot(path=str(ARTIFACTS / "ui-episode-over.png"))
            p.key(" ")  # Play (Space) after the end: a new episode of the same seed
            until(lambda: _state(api)["metrics"]["end"] == "running" and _state(api)["playing"])
            again = _state(api)
            assert again["playing"] and again["seed"] == state["seed"] and again["time_s"] < state["time_s"]
            p.page.get_by_text("Episode over").wait_for(state="hidden", timeout=10000)
            until(lambda: _state(api)["metrics"]["end"] != "running", 90)
            p.page.get_by_role("button", name="Run again").click()
            until(lambda: _state(api)["metrics"]["end"] == "running" and _state(api)["playing"])
            assert _state(api)["playing"] and _state(api)["time_s"] < state["time_s"]
        finally:
            p.close()
    finally:
        _stop(proc)


def test_save_over_an_existing_file_asks_first(pw, server):
    api, ui = server
    p = Page(pw, ui)
    try:
        name = _field(p.page, "Save as")
        assert name.input_value() == "my-paper.json"  # never a shipped network's name
        target = SAVES / "asked.json"
        target.write_text("{}")
        name.fill("asked.json")
        name.press("Enter")
        p.page.get_by_role("button", name="Save", exact=True).click()
        p.page.get_by_text("Replace asked.json?").wait_for(timeout=10000)
        p.page.get_by_role("button", name="Cancel").click()
        p.page.wait_for_timeout(1000)
        assert target.read_text() == "{}"  # nothing written
        p.page.get_by_role("button", name="Save", exact=True).click()
        p.page.get_by_role("button", name="Replace").click()
        p.page.get_by_text("saved asked.json").wait_for(timeout=10000)
        assert json.loads(target.read_text()) == _network(api)
    finally:
        p.close()


def test_a_refused_upload_shows_one_refusal_and_no_success(pw, server, tmp_path):
    api, ui = server
    p = Page(pw, ui)
    try:
        bad = tmp_path / "dupes.json"
        net = _network(api)
        bad.write_text(json.dumps({**net, "units": net["units"] + net["units"][:8]}))  # eight duplicate ids
        p.page.locator("input[type=file]").first.set_input_files(str(bad))
        p.page.get_by_text("dupes.json was not imported").wait_for(timeout=20000)
        p.page.wait_for_timeout(1500)
        assert p.page.get_by_text("File uploaded successfully").filter(visible=True).count() == 0
        assert p.page.get_by_text("more)").count() == 1  # the first problems, then how many more: one message
        p.page.screenshot(path=str(ARTIFACTS / "ui-refused-upload.png"))
        assert _network(api) == net
    finally:
        p.close()


def test_a_restarted_server_resumes_from_its_autosave_and_the_page_offers_to_discard(pw, tmp_path):
    folder = tmp_path / "saves"
    args = ("--networks-dir", str(folder), "--autosave-every", "1", "--scenario", "open")
    proc, api, ui = _serve(*args, fresh=False)
    _post(api, "/api/units", {"id": "kept_edit"})
    until(lambda: (folder / "autosave" / "paper.json").exists())
    _stop(proc)
    proc, api, ui = _serve(*args, fresh=False)
    try:
        assert "kept_edit" in [u["id"] for u in _network(api)["units"]]
        p = Page(pw, ui)
        try:
            p.page.get_by_text("Resumed from the autosave", exact=True).wait_for(timeout=10000)
            p.page.get_by_role("button", name="Discard them").click()
            until(lambda: "kept_edit" not in [u["id"] for u in _network(api)["units"]])
            assert "kept_edit" not in [u["id"] for u in _network(api)["units"]]
        finally:
            p.close()
    finally:
        err = _stop(proc)
    assert "resumed from the autosave" in err
    proc, api, ui = _serve(*args, "--fresh")  # the discard was autosaved; --fresh ignores the autosave anyway
    try:
        assert "kept_edit" not in [u["id"] for u in _network(api)["units"]]
    finally:
        assert "resumed" not in _stop(proc)
