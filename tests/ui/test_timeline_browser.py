"""The timeline in a real headless browser against a real ``serve``: scrub back with the slider and the arrow keys,
the inspector shows the recorded tick's values (as ``GET /api/recording/ticks/{tick}`` gives them), step into a
tick's network steps with tags in flight, resume from there and play. Screenshots go to test-artifacts/."""

from __future__ import annotations

import json
import re
import urllib.request
from pathlib import Path

import pytest

from tests.waiting import until

from .browser_server import ARGS, ARTIFACTS, CHROMIUM
from .test_browser import _screen

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="Debian chromium is not installed")]


def _get(api: int, path: str):
    return json.load(urllib.request.urlopen(f"http://127.0.0.1:{api}{path}", timeout=10))


def _post(api: int, path: str, body: dict | None = None):
    req = urllib.request.Request(f"http://127.0.0.1:{api}{path}", data=json.dumps(body or {}).encode(),
                                 headers={"Content-Type": "application/json"}, method="POST")
    return json.load(urllib.request.urlopen(req, timeout=30))


def _replaying(page) -> int | None:
    """The tick the indicator says is shown (None: live)."""
    text = page.get_by_text(re.compile(r"^replaying tick \d+$")).all_inner_texts()
    return int(text[0].split()[-1]) if text else None


def _until_replaying(page, tick: int | None = None) -> int | None:
    until(lambda: _replaying(page) is not None and (tick is None or _replaying(page) == tick), 15)
    return _replaying(page)


def _inspector_values(page, uid: str) -> tuple[float, float]:
    """A, O as the inspector shows them for ``uid``."""
    text = page.get_by_text(re.compile(r"A = [-+]\d\.\d{3}, O = ")).first.inner_text()
    a, o = re.search(r"A = ([-+]\d\.\d{3}), O = ([-+]\d\.\d{3})", text).groups()
    return float(a), float(o)


def _key(page, key: str) -> None:
    """A key press with the focus on the page, not on a field (viser's hotkeys skip fields)."""
    page.get_by_text("Timeline", exact=True).first.focus()
    page.evaluate("document.activeElement && document.activeElement.blur()")
    page.keyboard.press(key)


def test_scrub_back_step_into_a_tick_resume_and_play(server):
    from playwright.sync_api import sync_playwright

    api, ui = server
    ARTIFACTS.mkdir(exist_ok=True)
    _post(api, "/api/sim/pause")
    _post(api, "/api/sim/reset")
    _post(api, "/api/sim/step", {"ticks": 400})
    assert _get(api, "/api/recording")["last_tick"] == 400
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(f"http://127.0.0.1:{ui}/")
            page.get_by_role("button", name="Resume from here").wait_for(timeout=30000)
            _post(api, "/api/sim/play")

            # The slider: a click on its track's first quarter scrubs back, and the run pauses.
            slider = page.locator("label", has_text=re.compile(r"^Tick$")).locator(
                "xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]//*[contains(@class,'Slider-root')]").first
            slider.scroll_into_view_if_needed()
            box = slider.bounding_box()
            page.mouse.click(box["x"] + box["width"] * 0.25, box["y"] + box["height"] / 2)
            tick = _until_replaying(page)
            assert tick is not None and tick < 300
            state = _get(api, "/api/state")
            assert not state["playing"]
            assert page.get_by_text("scrubbing paused it").count() == 1

            # The inspector reads the recorded tick.
            page.mouse.click(*_screen(page, api, "speed"))
            page.get_by_text("speed (compute)").wait_for(timeout=10000)
            recorded = _get(api, f"/api/recording/ticks/{tick}")["units"]["speed"]
            until(lambda: _inspector_values(page, "speed") == (round(recorded["activation"], 3),
                                                                  round(recorded["output"], 3)), 10)
            assert _inspector_values(page, "speed") == (round(recorded["activation"], 3),
                                                         round(recorded["output"], 3))

            # Arrow keys: one tick, and with shift one second.
            _key(page, "ArrowLeft")
            assert _until_replaying(page, tick - 1) == tick - 1
            _key(page, "Shift+ArrowLeft")
            assert _until_replaying(page, tick - 21) == tick - 21
            _key(page, "ArrowRight")
            tick = _until_replaying(page, tick - 20)
            assert tick == _replaying(page)
            recorded = _get(api, f"/api/recording/ticks/{tick}")["units"]["speed"]
            until(lambda: _inspector_values(page, "speed") == (round(recorded["activation"], 3),
                                                                  round(recorded["output"], 3)), 10)
            assert _inspector_values(page, "speed") == (round(recorded["activation"], 3),
                                                         round(recorded["output"], 3))
            # The decision view draws the recorded tick's votes: its winner and margin as GET /api/explain?tick=N.
            why = _get(api, f"/api/explain?tick={tick}")
            margin = f"margin {why['margin']:.3f}"
            until(lambda: any(margin in t for t in page.get_by_text("runner-up").all_inner_texts()), 10)
            text = page.get_by_text("runner-up").first.inner_text()
            assert margin in text and f"{why['runner_up']['heading_deg']:+g} deg" in text, text
            page.screenshot(path=str(ARTIFACTS / "timeline-scrubbed.png"))

            # Into the network steps of the tick after a VMT: tags in flight on SAFE TRAJECTORY.
            vmt = tick - tick % 10
            for _ in range(tick - vmt):
                _key(page, "ArrowLeft")
            assert _until_replaying(page, vmt) == vmt
            for _ in range(2):  # the next tick's step 0 (inputs set), then its step 1
                page.get_by_role("button", name="+1 step").click()
                page.wait_for_timeout(300)
            page.get_by_text(re.compile(r"network step 1 of \d+")).wait_for(timeout=10000)
            assert _replaying(page) == vmt + 1
            steps = _get(api, f"/api/recording/ticks/{vmt + 1}/steps")
            assert any(u["tags"] for uid, u in steps[1]["units"].items() if uid.startswith("safe_trajectory"))
            page.wait_for_timeout(1500)  # the keys did not turn the view (the timeline puts the camera back)
            selected = page.get_by_text("safe_trajectory.7 (compute)")
            for _ in range(3):
                page.mouse.click(*_screen(page, api, "safe_trajectory.7"))
                until(selected.is_visible, 5)
                if selected.is_visible():
                    break
                # The click missed: in 3 CI runs of about 10 the view after the keys was not the one before
                # them (the camera held was read on viser's thread pool, after the page's turn; the keys now
                # hold it on the event loop, as the key arrives). Kept: Top view, and click again.
                _key(page, "t")
                page.wait_for_timeout(2500)
            selected.wait_for(timeout=5000)
            unit = steps[1]["units"]["safe_trajectory.7"]
            until(lambda: _inspector_values(page, "safe_trajectory.7") == (round(unit["activation"], 3),
                                                                              round(unit["output"], 3)), 10)
            page.wait_for_timeout(2000)  # the scene settles (software WebGL)
            page.screenshot(path=str(ARTIFACTS / "timeline-step-tags.png"))
            page.locator("canvas").first.screenshot(path=str(ARTIFACTS / "timeline-step-tags-canvas.png"))

            # Resume from here: the run goes back to that tick, paused; play goes on from it.
            page.get_by_role("button", name="Resume from here").click()
            until(lambda: _get(api, "/api/recording")["last_tick"] == vmt + 1, 10)
            state = _get(api, "/api/state")
            assert state["tick"] == vmt + 1 and not state["playing"]
            page.get_by_text(re.compile(r"^live$")).first.wait_for(timeout=10000)
            page.get_by_role("button", name="Play").click()
            until(lambda: _get(api, "/api/state")["tick"] > vmt + 20, 15)
            assert _get(api, "/api/state")["playing"] and _get(api, "/api/recording")["last_tick"] > vmt + 20
            page.screenshot(path=str(ARTIFACTS / "timeline-resumed.png"))
        finally:
            browser.close()
