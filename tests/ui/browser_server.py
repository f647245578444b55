"""What the browser tests share (tests/ui/*browser*.py): a real ``serve`` on free ports, and its state over REST."""

from __future__ import annotations

import atexit
import json
import shutil
import subprocess
import sys
import tempfile
import urllib.request
from pathlib import Path

from finegrain.bench.clients import free_port
from tests.waiting import answers, until

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts"
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
SAVES = Path(tempfile.mkdtemp(prefix="finegrain-ui-saves-"))  # saves and autosaves of these tests go here
atexit.register(shutil.rmtree, SAVES, ignore_errors=True)
_START: dict = {}  # api port -> the network the server started with (its camera is fitted to it)


def _state(api: int) -> dict:
    return json.load(urllib.request.urlopen(f"http://127.0.0.1:{api}/api/state", timeout=5))


def _network(api: int) -> dict:
    return json.load(urllib.request.urlopen(f"http://127.0.0.1:{api}/api/network", timeout=5))


def _serve(*extra: str, fresh: bool = True):
    """A real ``serve``, once both its ports answer; ``fresh``: not resumed from an autosave an earlier test left
    in SAVES. Returns (process, api port, ui port)."""
    api, ui = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "finegrain", "serve", "--port", str(api), "--viser-port", str(ui),
                             "--networks-dir", str(SAVES), "--db", str(SAVES / "finegrain.db"), "--max-body-mb", "1",
                             *(["--fresh"] if fresh else []), *extra],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    until(lambda: answers(lambda: _state(api)) and answers(lambda: urllib.request.urlopen(f"http://127.0.0.1:{ui}/",
                                                                                          timeout=2)), 30, poll=0.3)
    _START[api] = _network(api)  # the camera is fitted to the network the server started with
    return proc, api, ui
