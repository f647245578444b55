"""The soak: the live server (runtime, UI, gate, REST) under random valid and invalid use from HTTP and UI
clients for a bounded time (``--soak-seconds``, default 100). Prints its report; see app/bench/soak.py."""

from __future__ import annotations

from app.bench import soak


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
    assert r["runtime_alive"] and r["faults"] == 0 and r["max_snapshot_age_s"] < 3.0
    assert r["ui_clients_left"] == 0 and r["ui_client_state_left"] == 0
    assert r["scene_nodes"][0] == r["scene_nodes"][1]
    assert r["threads"][1] <= r["threads"][0] + 20  # thread pools, not a thread per client (there were many)
    # Memory is flat once the undo log (200 networks) is full: the last two thirds add little.
    timeline = [m for t, m in r["rss_timeline"] if t >= r["seconds"] / 3]
    assert timeline and max(timeline) - timeline[0] < 40, r["rss_timeline"]
