"""``serve`` (finegrain/server.py) as a user runs it: both ports answer, SIGTERM ends it, a taken port is one message;
and the soak: the live server (runtime, UI, gate, REST) under random valid and invalid use from HTTP and UI
clients for a bounded time (``--soak-seconds``, default 100). Prints its report; see finegrain/bench/soak.py."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from finegrain.bench import soak
from finegrain.bench.clients import free_port
from finegrain.ui.network_view import SHADES
from tests.waiting import answers, until

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_the_live_server_under_random_use_loses_nothing_and_leaks_nothing(request):
    r = soak.run(seconds=request.config.getoption("--soak-seconds"), seed=1)
    print("\n" + soak.format(r))
    assert r["requests"] > 500 and r["ui_connects"] >= 10
    assert not r["server_errors"] and all(int(code) < 500 for code in r["statuses"])
    # Every kind of bad input was refused with its own 4xx, and nothing else was refused.
    refused = {k.rsplit(" ", 1)[0]: int(k.rsplit(" ", 1)[1]) for k in r["by_kind"] if not k.endswith(" 200")}
    assert {"weight", "nan", "string_number", "newer_version", "unknown_key", "bad_save_path"} <= set(refused)
    assert refused["oversize"] == 413 and refused["foreign_host"] == 400 and refused["cross_origin"] == 403
    assert set(refused) <= {"weight", "nan", "string_number", "unknown_unit", "newer_version", "oversize",
                            "foreign_host", "cross_origin", "unknown_key", "bad_save_path",
                            "add_link", "patch_unit", "delete_unit", "undo", "redo"}  # the last: raced by others
    assert r["revision"] == r["accepted_changes"]
    # The loop never hangs: a bound for a stuck loop, not a speed (a loaded 2-core machine has kept the
    # newest snapshot 4 s old while the soak's own clients and other jobs held the cores).
    assert r["runtime_alive"] and r["faults"] == 0 and r["max_snapshot_age_s"] < 20.0
    assert r["ui_clients_left"] == 0 and r["ui_client_state_left"] == 0
    # The scene keeps the nodes it had; the only ones that come are links' meshes of a color (kind and shade of
    # |weight|) that no link had before: at most 3 x SHADES of them, so nothing grows with use.
    link_mesh = re.compile(rf"/network/links/[0-2]_[1-{SHADES}]")
    assert all(link_mesh.fullmatch(n) for n in r["scene_nodes_added"] + r["scene_nodes_removed"]), r
    assert r["threads"][1] <= r["threads"][0] + 20  # thread pools, not a thread per client (there were many)
    # Memory is flat once the undo log (200 networks) is full: the last two thirds add little.
    timeline = [m for t, m in r["rss_timeline"] if t >= r["seconds"] / 3]
    assert timeline and max(timeline) - timeline[0] < 40, r["rss_timeline"]


@pytest.mark.slow
def test_serve_answers_on_both_ports_and_exits_on_sigterm():
    api, ui = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "finegrain", "serve", "--port", str(api), "--viser-port", str(ui)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        def get_state() -> dict:
            return json.load(urllib.request.urlopen(f"http://127.0.0.1:{api}/api/state", timeout=2))

        ui_page = lambda: urllib.request.urlopen(f"http://127.0.0.1:{ui}/", timeout=2).read()  # noqa: E731
        assert until(lambda: answers(get_state) and answers(ui_page), 30, poll=0.3), "both servers answer"
        state = get_state()
        assert ui_page() and state["revision"] == 0
        assert until(lambda: get_state()["time_s"] > state["time_s"])  # it runs in real time
        proc.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        out, err = proc.communicate(timeout=10)
        assert time.monotonic() - t0 < 5.0
        assert f"http://127.0.0.1:{ui}/" in out and f"http://127.0.0.1:{api}/" in out
        assert "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.slow
def test_serve_exits_with_a_message_when_the_ui_port_is_taken():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        r = subprocess.run([sys.executable, "-m", "finegrain", "serve", "--port", str(free_port()), "--viser-port",
                            str(taken.getsockname()[1]), "--autosave-every", "0"], cwd=ROOT, capture_output=True,
                           text=True, timeout=60)
    assert r.returncode == 1 and "could not listen" in r.stderr and "Traceback" not in r.stderr, r.stderr
