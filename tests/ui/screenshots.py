"""The guide's screenshots (static/docs/images/): a real ``finegrain serve`` shot in Debian chromium.

    python -m tests.ui.screenshots          # needs /usr/bin/chromium and Playwright (the test install)

Each shot: the paper network after a few seconds of play, at 1280x720 and 1920x1080; then a unit selected (the
right panel's inspector) and the Edit tab. Look at the PNGs before committing them.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
IMAGES = ROOT / "static" / "docs" / "images"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _answers(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=2):
            return True
    except OSError:
        return False


def _wait(condition, timeout: float) -> None:
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise TimeoutError("the server did not answer")
        time.sleep(0.3)


def shoot(page, name: str, wait_s: float) -> None:
    time.sleep(wait_s)  # the vehicle drives on; software WebGL renders a few frames a second
    page.screenshot(path=str(IMAGES / name))
    print(IMAGES / name)


def main() -> int:
    from playwright.sync_api import sync_playwright

    from finegrain.bench.clients import free_port

    api, ui = free_port(), free_port()
    saves = tempfile.mkdtemp(prefix="finegrain-shots-")
    proc = subprocess.Popen([sys.executable, "-m", "finegrain", "serve", "--port", str(api), "--viser-port", str(ui),
                             "--networks-dir", saves, "--fresh", "--seed", "3"], cwd=ROOT)
    try:
        _wait(lambda: _answers(f"http://127.0.0.1:{api}/api/state") and _answers(f"http://127.0.0.1:{ui}/"), 60)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
            for width, height in ((1280, 720), (1920, 1080)):
                page = browser.new_page(viewport={"width": width, "height": height})
                page.goto(f"http://127.0.0.1:{ui}/")
                page.get_by_role("button", name="Close the tour").click(timeout=30000)
                close = page.locator(".mantine-Notification-closeButton")  # viser's "Software WebGL" notice
                close.first.click(timeout=10000)
                shoot(page, f"ui-{width}x{height}.png", 8)
                if width == 1280:
                    page.get_by_role("tab", name="Help").click()
                    shoot(page, "ui-help-tab.png", 2)
                    page.get_by_role("tab", name="Edit").click()
                    shoot(page, "ui-edit-tab.png", 2)
                page.close()
            browser.close()
    finally:
        proc.terminate()
        proc.wait(10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
