"""The Studies folder in a real headless browser against a real ``serve``: start a study of the running network
against the other arbitration, watch its progress while the live loop runs, click a failed row, and land in the
timeline at the tick its failure began (the live runtime paused there). Screenshots go to test-artifacts/."""

from __future__ import annotations

import json
import re
import urllib.request
from pathlib import Path

import pytest

from tests.waiting import until

from .browser_server import ARGS, ARTIFACTS, CHROMIUM
from .test_browser import _field
from .test_timeline_browser import _replaying

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="Debian chromium is not installed")]


def _get(api: int, path: str):
    return json.load(urllib.request.urlopen(f"http://127.0.0.1:{api}{path}", timeout=10))


def _post(api: int, path: str):
    req = urllib.request.Request(f"http://127.0.0.1:{api}{path}", data=b"{}",
                                 headers={"Content-Type": "application/json"}, method="POST")
    return json.load(urllib.request.urlopen(req, timeout=30))


def _choose(page, label: str, option: str) -> None:
    """Pick ``option`` of viser's dropdown ``label``."""
    _field(page, label).click()
    page.get_by_role("option", name=option).first.click()


def test_run_a_study_watch_it_click_a_failed_row_and_land_at_its_failure(server, pw):
    api, ui = server
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
    try:
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        page.goto(f"http://127.0.0.1:{ui}/")
        page.get_by_text("Studies", exact=True).first.click()
        _field(page, "Seeds").wait_for(state="visible", timeout=20000)
        _choose(page, "Against", "the other arbitration (priority)")
        _choose(page, "Study difficulty", "hard")
        seeds = _field(page, "Seeds")
        seeds.fill("0-3")
        seeds.press("Enter")
        _post(api, "/api/sim/reset")
        _post(api, "/api/sim/play")
        page.get_by_role("button", name="Run study").click()
        page.get_by_text(re.compile(r"^study [0-9a-f]{12} running")).first.wait_for(timeout=60000)
        tick_before = _get(api, "/api/state")["tick"]
        assert until(lambda: _get(api, "/api/state")["tick"] > tick_before + 20, 10)  # the live loop runs on
        page.get_by_text(re.compile(r"^study [0-9a-f]{12} done: 8 of 8 episodes$")).first.wait_for(timeout=240000)
        page.get_by_text("page 1 of 1 (8 rows)").wait_for(timeout=20000)
        page.screenshot(path=str(ARTIFACTS / "studies-done-1280x720.png"))
        failed = page.get_by_role("button", name=re.compile(r"^row \d+ · seed \d+ · (stuck|time).* at tick \d+ · "))
        until(lambda: failed.count() > 0, 20)
        label = failed.first.inner_text()
        row, tick = int(label.split()[1]), int(re.search(r"at tick (\d+)", label).group(1))
        failed.first.click()
        assert until(lambda: _replaying(page) == tick, 120)  # the timeline opened at the failure
        state = _get(api, "/api/state")
        assert state["tick"] == tick and not state["playing"] and state["arbitration"] in ("fusion", "priority")
        assert _get(api, "/api/recording")["last_tick"] == tick
        study = next(s for s in _get(api, "/api/studies") if s["total"] == 8)
        want = next(r for r in _get(api, f"/api/studies/{study['id']}/rows") if r["row"] == row)
        assert (state["seed"], state["arbitration"], state["difficulty"]) == (want["seed"], want["arbitration"],
                                                                             "hard")
        page.screenshot(path=str(ARTIFACTS / "studies-replay-1280x720.png"))
        page.set_viewport_size({"width": 1920, "height": 1080})
        page.wait_for_timeout(1500)  # the canvas re-renders at the new size: time passes on purpose
        page.screenshot(path=str(ARTIFACTS / "studies-replay-1920x1080.png"))
    finally:
        browser.close()
