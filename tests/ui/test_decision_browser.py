"""Explaining and experimenting in a real headless browser against a real `serve`: the decision view, a clamp
set with the inspector's slider, and a breakpoint set from the inspector that pauses the run with its message."""

from __future__ import annotations

import json
import urllib.request

import pytest

from tests.waiting import until

from .browser_server import ARTIFACTS, _state
from .test_browser import _field, _open, _screen, pytestmark  # noqa: F401


def _breakpoints(api: int) -> list:
    return json.load(urllib.request.urlopen(f"http://127.0.0.1:{api}/api/breakpoints", timeout=5))


@pytest.mark.slow
def test_decision_view_clamp_with_the_slider_and_a_breakpoint_from_the_inspector(server):
    from playwright.sync_api import sync_playwright

    api, ui = server
    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser, page = _open(p, ui)
        try:
            # The decision view: the Decision folder names the winner, the runner-up and the margin.
            page.get_by_text("margin").first.wait_for(timeout=20000)
            text = page.get_by_text("runner-up").first.inner_text()
            assert "deg" in text
            page.wait_for_timeout(1500)
            page.screenshot(path=str(ARTIFACTS / "ui-decision-fan.png"))

            # Clamp obstacle.7 with the inspector's slider (its number box, as a user types into it).
            page.mouse.click(*_screen(page, api, "obstacle.7"))
            page.get_by_text("obstacle.7 (input)").wait_for(timeout=10000)
            box = _field(page, "Clamp to").locator(
                "xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]//input[not(@type='hidden')]").last
            box.fill("1")
            box.press("Enter")
            until(lambda: _state(api)["clamps"] == {"obstacle.7": 1.0})
            assert _state(api)["clamps"] == {"obstacle.7": 1.0}
            assert _state(api)["units"]["obstacle.7"]["output"] == 1.0
            page.get_by_text("clamped at +1.000").first.wait_for(timeout=10000)
            page.screenshot(path=str(ARTIFACTS / "ui-clamped.png"))

            # A breakpoint from the inspector on TURN CHOICES: the run pauses at the tick a tag arrives.
            page.mouse.click(*_screen(page, api, "turn_choices.7"))
            page.get_by_text("turn_choices.7 (compute)").wait_for(timeout=10000)
            for op in ("reset", "play"):  # the episode may have ended (the goal) while the page loaded
                urllib.request.urlopen(urllib.request.Request(f"http://127.0.0.1:{api}/api/sim/{op}", method="POST"),
                                       timeout=5)
            page.get_by_role("button", name="Break when the tag arrives").click()
            until(lambda: _breakpoints(api) != [])
            assert [b["kind"] for b in _breakpoints(api)] == ["tag_arrives"]
            until(lambda: _state(api)["paused_by"] is not None, timeout=15)
            state = _state(api)
            assert state["paused_by"]["kind"] == "tag_arrives" and not state["playing"]
            assert state["paused_by"]["tick"] == state["tick"]
            page.get_by_text("Paused by breakpoint").first.wait_for(timeout=10000)
            assert page.get_by_text(state["paused_by"]["text"]).count() >= 1
            page.wait_for_timeout(1000)
            page.screenshot(path=str(ARTIFACTS / "ui-paused-by-breakpoint.png"))

            # Release the clamp from the inspector: the input takes up its stream again.
            page.mouse.click(*_screen(page, api, "obstacle.7"))
            page.get_by_text("obstacle.7 (input)").wait_for(timeout=10000)
            page.get_by_role("button", name="Release clamp").click()
            until(lambda: _state(api)["clamps"] == {})
            assert _state(api)["clamps"] == {}
        finally:
            browser.close()
    for bp in _breakpoints(api):
        urllib.request.urlopen(urllib.request.Request(f"http://127.0.0.1:{api}/api/breakpoints/{bp['id']}",
                                                      method="DELETE"), timeout=5)
