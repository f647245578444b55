"""The viser UI in a real headless browser (Debian chromium driven by Playwright) against a real `serve`."""

from __future__ import annotations

import json
import os
import re
import signal
import time
import urllib.request
from pathlib import Path

import pytest

from tests.waiting import until

from .browser_server import _START, ARGS, ARTIFACTS, CHROMIUM, ROOT, SAVES, _network, _serve, _state

pytestmark = [pytest.mark.slow,  # a real browser and a real `serve` per test: the full run only
              pytest.mark.skipif(not Path(CHROMIUM).exists() and os.environ.get("CI") != "true",
                                 reason="Debian chromium is not installed (.ci/run installs it)")]


def _open(p, ui: int):
    browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
    pg = browser.new_page(viewport={"width": 1400, "height": 800}, accept_downloads=True)
    pg.goto(f"http://127.0.0.1:{ui}/")
    pg.get_by_role("button", name="Pause").wait_for(timeout=30000)
    pg.get_by_role("button", name="Close the tour").click(timeout=20000)  # a first visit opens the tour
    return browser, pg


@pytest.fixture(scope="module")
def page(pw, server):
    browser, pg = _open(pw, server[1])
    yield pg
    browser.close()


def _field(page, label: str):
    """viser's text input next to its label."""
    return page.locator("label", has_text=label).locator(
        "xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]//input").first


def _type(page, label: str, text: str) -> None:
    f = _field(page, label)
    f.fill(text)
    f.press("Enter")


def _expand(page, folder: str, label: str) -> None:
    """Open a form folder of the Edit tab unless it is open already (the page is shared by the tests here)."""
    if not _field(page, label).is_visible():
        page.get_by_role("tab", name="Edit").click()
    if not _field(page, label).is_visible():
        page.get_by_text(folder, exact=True).first.click()
        _field(page, label).wait_for(state="visible", timeout=10000)


def _submit_and_find(page, api: int, folder: str, label: str, value: str, kind: str) -> None:
    """Open a form folder, type ``value`` into ``label``, press its button, and expect the
    network's ``kind`` list to gain an object with that id."""
    _expand(page, folder, label)
    _type(page, label, value)
    page.get_by_role("button", name=folder).click()
    until(lambda: value in [o["id"] for o in _network(api)[kind]])
    assert value in [o["id"] for o in _network(api)[kind]]


def test_adding_a_unit_and_a_link_through_the_forms_changes_the_network(page, server):
    api = server[0]
    _submit_and_find(page, api, "Add unit", "Unit id", "probe", "units")
    _expand(page, "Add link", "Source")
    _type(page, "Source", "speed")
    _type(page, "Target", "probe")
    page.get_by_role("button", name="Add link").click()
    until(lambda: _network(api)["links"][-1]["target"] == "probe")
    assert _network(api)["links"][-1] == {"source": "speed", "target": "probe", "weight": 0.5}
    # A refused link (into an input unit) is shown and changes nothing.
    before = _network(api)
    _type(page, "Target", "length.0")
    page.get_by_role("button", name="Add link").click()
    page.get_by_text("refused, nothing changed").first.wait_for(timeout=10000)
    assert _network(api) == before
    page.screenshot(path=str(ARTIFACTS / "ui-forms.png"))


def test_add_group_and_behavior_fragment_from_the_page(page, server, tmp_path):
    api = server[0]
    _submit_and_find(page, api, "Add group", "Group id", "scratch", "groups")
    frag = tmp_path / "watch_speed.json"
    frag.write_text(json.dumps({
        "format": "finegrain.fragment", "version": 1, "behaviors": [{"id": "watch_speed", "level": 3}],
        "groups": [{"id": "watch", "behavior": "watch_speed"}], "units": [{"id": "watch", "group": "watch"}],
        "links": [{"source": "speed", "target": "watch", "weight": 1}]}))
    page.locator("input[type=file]").nth(1).set_input_files(str(frag))
    until(lambda: "watch_speed" in [b["id"] for b in _network(api)["behaviors"]])
    assert "watch_speed" in [b["id"] for b in _network(api)["behaviors"]]
    page.get_by_text("WATCH_SPEED", exact=False).first.wait_for(timeout=10000)  # its switch appears


def test_export_downloads_the_running_network(page, server):
    with page.expect_download(timeout=20000) as info:
        page.get_by_role("button", name="Export network JSON").click()
    path = info.value.path()
    assert json.loads(Path(path).read_text()) == _network(server[0])


def test_an_import_says_what_it_loaded_and_how_long_it_took(page, server, tmp_path):
    before = _network(server[0])
    level1 = json.loads((ROOT / "networks" / "paper_level1.json").read_text())
    path = tmp_path / "level1.json"
    path.write_text(json.dumps(level1))
    page.locator("input[type=file]").first.set_input_files(str(path))
    page.get_by_text("level1.json imported").wait_for(timeout=20000)
    said = page.get_by_text(f"loaded {len(level1['units'])} units, {len(level1['links'])} links in ")
    said.first.wait_for(timeout=5000)
    assert re.search(r"in \d+\.\d s \(read \d+\.\d s, installed \d+\.\d s\)", said.first.inner_text())
    assert _network(server[0]) == level1
    urllib.request.urlopen(urllib.request.Request(f"http://127.0.0.1:{server[0]}/api/undo", method="POST"), timeout=5)
    until(lambda: _network(server[0]) == before)


def test_an_invalid_upload_shows_an_error_and_changes_nothing(page, server, tmp_path):
    before = _network(server[0])
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**before, "version": 7}))
    page.locator("input[type=file]").first.set_input_files(str(bad))
    page.get_by_text("bad.json was not imported").wait_for(timeout=20000)
    assert page.get_by_text("version 7 is newer").count() >= 1
    page.screenshot(path=str(ARTIFACTS / "ui-invalid-upload.png"))
    assert _network(server[0]) == before


def test_adding_pursue_goal_to_level_1_makes_the_vehicle_reach_the_goal(pw):
    proc, api, ui = _serve("--network", "networks/paper_level1.json", "--scenario", "open")
    browser, pg = _open(pw, ui)
    try:
        assert _state(api)["metrics"]["end"] == "running"
        pg.get_by_role("button", name="Add PURSUE GOAL").click()
        until(lambda: _state(api)["revision"] >= 1, 15)
        assert any(b["id"] == "pursue_goal" for b in _network(api)["behaviors"])
        req = urllib.request.Request(f"http://127.0.0.1:{api}/api/sim/settings", method="PUT",
                                     data=json.dumps({"speed_factor": 10}).encode(),
                                     headers={"Content-Type": "application/json"})
        urllib.request.urlopen(req, timeout=5)
        until(lambda: _state(api)["metrics"]["end"] != "running", 60)
        m = _state(api)["metrics"]
        pg.screenshot(path=str(ARTIFACTS / "ui-pursue-goal-reached.png"))
        assert m["reached_goal"] and m["collisions"] == 0, m
    finally:
        browser.close()
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)
def test_page_loads_and_the_canvas_is_not_blank(page):
    from PIL import Image

    page.wait_for_timeout(3000)
    shot = ARTIFACTS / "ui-loaded.png"
    page.screenshot(path=str(shot))
    img = Image.open(shot).convert("L").crop((320, 20, 1060, 780))  # the 3D view, left of the panel
    lo, hi = img.getextrema()
    assert hi - lo > 100, "the scene shows obstacles against the ground"
    colors = len(set(img.getdata()))
    assert colors > 20
    # The plot of chosen turn and speed (viser's uPlot) is drawn, and fills as time goes on.
    plot = page.locator(".uplot").first
    plot.scroll_into_view_if_needed()
    page.wait_for_timeout(1500)
    assert plot.is_visible()
    plot.screenshot(path=str(ARTIFACTS / "ui-plot.png"))


def test_reset_play_and_pause_buttons_drive_the_runtime(page, server):
    api = server[0]
    page.get_by_role("button", name="Reset").click()
    until(lambda: _state(api)["tick"] <= 40)  # back to the start
    page.get_by_role("button", name="Play").click()
    assert until(lambda: _state(api)["time_s"] > 0)
    running = _state(api)
    assert running["playing"] and running["time_s"] > 0
    page.get_by_role("button", name="Pause").click()
    until(lambda: not _state(api)["playing"])
    paused = _state(api)
    assert not paused["playing"]
    time.sleep(0.5)  # time passes on purpose: a paused run does not move
    assert _state(api)["time_s"] == paused["time_s"]
    page.get_by_role("button", name="Play").click()
    assert until(lambda: _state(api)["time_s"] > paused["time_s"])
    later = _state(api)
    assert later["playing"] and later["time_s"] > paused["time_s"]
    page.screenshot(path=str(ARTIFACTS / "ui-playing.png"))


def _screen(page, api: int, unit_id: str) -> tuple[float, float]:
    """Where a unit's circle is on the page, from the camera the UI fits to the page's canvas (top-down)."""
    from finegrain.model import parse_network
    from finegrain.ui.camera import fitted_view
    from finegrain.ui.layout import FIELD_M, layout

    start = parse_network(json.dumps(_START[api]))
    net = parse_network(json.dumps(_network(api)))
    box = page.locator("canvas[data-engine]").first.bounding_box()
    view = fitted_view((FIELD_M, FIELD_M), start, box["width"] / box["height"])
    x, y = view.project(layout(net)[net.unit_index()[unit_id]], box["width"], box["height"])
    return box["x"] + x, box["y"] + y


def test_each_browser_has_its_own_selection_and_unit_history(pw, page, server):
    api = server[0]
    other_browser, other = _open(pw, server[1])
    try:
        for pg, uid in ((page, "speed"), (other, "chosen_safe_path_value")):
            pg.get_by_role("tab", name="Selection").click()  # the inspector's tab (the forms' may be open)
            pg.mouse.click(*_screen(pg, api, uid))
        page.get_by_text("speed (compute)").wait_for(timeout=10000)
        other.get_by_text("chosen_safe_path_value (compute)").wait_for(timeout=10000)
        assert page.get_by_text("chosen_safe_path_value (compute)").count() == 0
        assert other.get_by_text("speed (compute)").count() == 0
        # Each browser's history plot of its unit: a second uPlot, in its own "Selected unit" folder.
        plots = other.locator(".uplot")
        until(lambda: plots.count() >= 2)
        plots.nth(1).scroll_into_view_if_needed()
        other.wait_for_timeout(1500)
        assert plots.nth(1).is_visible()
        plots.nth(1).screenshot(path=str(ARTIFACTS / "ui-unit-history.png"))
        other.screenshot(path=str(ARTIFACTS / "ui-second-browser.png"))
    finally:
        other_browser.close()


def test_run_fields_follow_a_change_made_through_the_api(page, server):
    api = server[0]
    req = urllib.request.Request(f"http://127.0.0.1:{api}/api/sim/settings", method="PUT",
                                 data=json.dumps({"speed_factor": 2.5, "arbitration": "priority"}).encode(),
                                 headers={"Content-Type": "application/json"})
    urllib.request.urlopen(req, timeout=5)
    speed = page.locator("label", has_text="Speed factor").locator(
        "xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]//input[not(@type='hidden')]").last
    until(lambda: speed.input_value() == "2.5")
    assert speed.input_value() == "2.5"
    assert page.get_by_text("priority").count() >= 1
    assert _state(api)["speed_factor"] == 2.5  # the page's own field update did not echo back a change
    urllib.request.urlopen(urllib.request.Request(
        f"http://127.0.0.1:{api}/api/sim/settings", method="PUT", data=b'{"speed_factor": 1, "arbitration": "fusion"}',
        headers={"Content-Type": "application/json"}), timeout=5)


def test_dragging_a_unit_moves_it(page, server):
    api = server[0]
    before = {u["id"]: u for u in _network(api)["units"]}["speed"]["position"]
    x, y = _screen(page, api, "speed")
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 11):
        page.mouse.move(x - 4 * k, y + 3 * k)
        page.wait_for_timeout(40)
    page.mouse.up()
    until(lambda: {u["id"]: u for u in _network(api)["units"]}["speed"]["position"] != before)
    after = {u["id"]: u for u in _network(api)["units"]}["speed"]["position"]
    assert after[0] < before[0] and after[1] < before[1], (before, after)  # left and down on the page
    # A selected link's weight (slider, typed text) and delete: tests/ui/test_editing_browser.py.


def test_save_from_the_page_writes_the_running_network_and_refuses_a_path_out(page, server):
    api = server[0]
    _type(page, "Save as", "from-ui.json")
    page.get_by_role("button", name="Save", exact=True).click()
    page.get_by_text("saved from-ui.json").wait_for(timeout=10000)
    assert json.loads((SAVES / "from-ui.json").read_text()) == _network(api)
    _type(page, "Save as", "../outside.json")
    page.get_by_role("button", name="Save", exact=True).click()
    page.get_by_text("refused, nothing changed").first.wait_for(timeout=10000)
    assert not (SAVES.parent / "outside.json").exists()


def test_an_upload_over_the_limit_is_refused_with_a_message(page, server, tmp_path):
    before = _network(server[0])
    big = tmp_path / "big.json"
    big.write_text(json.dumps({**before, "description": "x" * 9000, "meta": {"pad": "y" * 1_100_000}}))
    page.locator("input[type=file]").first.set_input_files(str(big))
    page.get_by_text("big.json was not read").wait_for(timeout=30000)
    assert page.get_by_text("the limit is 1048576").count() >= 1
    page.screenshot(path=str(ARTIFACTS / "ui-upload-too-big.png"))
    assert _network(server[0]) == before
