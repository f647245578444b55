"""The A/B view in a real headless browser against a real `serve`: opened from the A/B folder (B: the paper
network under priority arbitration, seed 2), B's ghost vehicle and trail beside A's, the first differing tick
shown on the timeline with both decisions side by side; screenshots at 1280x720 and 1920x1080."""

from __future__ import annotations

import json
import urllib.error
import urllib.request

import pytest

from tests.waiting import until

from .browser_server import ARGS, ARTIFACTS, CHROMIUM, _state
from .test_browser import _field, pytestmark  # noqa: F401


def _ab(api: int) -> dict | None:
    try:
        return json.load(urllib.request.urlopen(f"http://127.0.0.1:{api}/api/ab", timeout=10))
    except urllib.error.HTTPError as exc:
        if exc.code == 404:
            return None
        raise


def _post(api: int, path: str) -> None:
    urllib.request.urlopen(urllib.request.Request(f"http://127.0.0.1:{api}{path}", method="POST"), timeout=10)


def _shoot(page, name: str) -> None:
    page.get_by_text("A/B seed").first.scroll_into_view_if_needed()
    page.wait_for_timeout(1500)  # software WebGL: let the last scene change render
    page.screenshot(path=str(ARTIFACTS / name))


@pytest.mark.slow
def test_the_ab_view_shows_both_vehicles_the_diff_and_the_first_differing_tick(server, pw):
    api, ui = server
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
    try:
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        page.goto(f"http://127.0.0.1:{ui}/")
        page.get_by_role("button", name="Pause").wait_for(timeout=30000)
        page.get_by_role("button", name="Close the tour").click(timeout=20000)
        page.get_by_text("A/B", exact=True).first.click()
        seed = _field(page, "A/B seed")
        seed.wait_for(state="visible", timeout=10000)
        seed.fill("2")
        seed.press("Enter")
        page.wait_for_timeout(500)
        page.get_by_role("button", name="Open A/B").click()
        until(lambda: _ab(api) is not None, timeout=20)
        info = _ab(api)
        assert info["label"] == "priority arbitration" and _state(api)["seed"] == 2
        _post(api, "/api/sim/play")
        until(lambda: (_ab(api) or {}).get("b_last_tick", 0) >= 120, timeout=60)
        _post(api, "/api/sim/pause")
        info = _ab(api)
        first = info["first_command_difference"]
        assert first["tick"] == 10 and info["first_pose_difference"]["tick"] == 15
        assert info["flipped_by"] == "trajectory_selection"
        page.get_by_text("commands first differ at tick 10").first.wait_for(timeout=15000)
        page.get_by_text("flipped by trajectory_selection").first.wait_for(timeout=15000)
        _shoot(page, "ab-apart-1280x720.png")

        page.get_by_role("button", name="Go to the first difference").click()
        page.get_by_text(f"replaying tick {first['recorded_tick']}").first.wait_for(timeout=15000)
        _shoot(page, "ab-first-difference-1280x720.png")
        page.set_viewport_size({"width": 1920, "height": 1080})
        _shoot(page, "ab-first-difference-1920x1080.png")
        page.get_by_role("button", name="Live").click()
        page.get_by_text("**live**").count()
        _shoot(page, "ab-apart-1920x1080.png")
        page.get_by_role("button", name="Close A/B").click()
        until(lambda: _ab(api) is None, timeout=15)
    finally:
        browser.close()
