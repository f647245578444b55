"""Saving never loses a file: atomic writes with a backup, names kept in their folder, start-up recovery,
format upgrades, and the implementation's size limits. Saves leave nothing in the networks folder but networks
and their backups; the save lock lives elsewhere and is the same for every process."""

from __future__ import annotations

import fcntl
import json
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from finegrain.model import (
    NetworkError,
    NetworkStore,
    StoreError,
    backup_of,
    dump_network,
    load_network,
    load_or_recover,
    validate_network,
)
from finegrain.model import io as model_io
from finegrain.model.schema import MAX_TEXT, MAX_UNITS
from finegrain.model.store import lock_path

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "networks" / "paper.json"
LEVEL1 = ROOT / "networks" / "paper_level1.json"


def _all_files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_saves_and_autosaves_leave_only_the_files_and_their_backups(tmp_path):
    store = NetworkStore(tmp_path)
    net = load_network(PAPER)
    for _ in range(2):
        store.save("mine.json", net)
        store.save("autosave/paper.json", net)
    assert _all_files(tmp_path) == ["autosave", "autosave/paper.json", "autosave/paper.json.bak", "mine.json",
                                    "mine.json.bak"]


_HOLD = """
import fcntl, sys
from pathlib import Path
from finegrain.model.store import lock_path
with open(lock_path(Path(sys.argv[1])), "a") as f:
    fcntl.flock(f, fcntl.LOCK_EX)
    print("held", flush=True)
    sys.stdin.readline()
"""


def test_another_process_holding_the_save_lock_holds_it_for_this_folder_only(tmp_path):
    (tmp_path / "other").mkdir()
    proc = subprocess.Popen([sys.executable, "-c", _HOLD, str(tmp_path)], cwd=ROOT, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline() == "held\n"
        assert lock_path(tmp_path) == lock_path(tmp_path / "." / "other" / "..")
        assert not lock_path(tmp_path).is_relative_to(tmp_path)
        with open(lock_path(tmp_path), "a") as f, pytest.raises(BlockingIOError):
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with open(lock_path(tmp_path / "other"), "a") as f:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)  # another folder: free
            fcntl.flock(f, fcntl.LOCK_UN)
    finally:
        proc.communicate("done\n", timeout=10)
    with open(lock_path(tmp_path), "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)  # released with the process


# --- atomic saves, names, recovery, upgrades, limits -----------------------------------------------------


def test_a_save_replaces_the_file_and_keeps_the_previous_version(tmp_path):
    store = NetworkStore(tmp_path)
    store.save("mine.json", load_network(LEVEL1))
    store.save("mine.json", load_network(PAPER))
    assert load_network(tmp_path / "mine.json") == load_network(PAPER)
    assert load_network(backup_of(tmp_path / "mine.json")) == load_network(LEVEL1)
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".finegrain")) == [
        "mine.json", "mine.json.bak"]  # no temporary file left


_HALF_WRITE = """
import resource, signal, sys
from finegrain.model import NetworkStore, load_network
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
try:
    NetworkStore(sys.argv[1]).save("mine.json", load_network(sys.argv[2]))
except OSError as exc:
    print("failed:", exc.strerror)
"""


def test_a_write_that_fails_half_way_leaves_the_old_file_and_no_temporary_file(tmp_path):
    store = NetworkStore(tmp_path)
    store.save("mine.json", load_network(LEVEL1))
    before = (tmp_path / "mine.json").read_bytes()
    assert len(dump_network(load_network(PAPER))) > 20000  # so the real write runs out of room half-way
    r = subprocess.run([sys.executable, "-c", _HALF_WRITE, str(tmp_path), str(PAPER)], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert "failed: File too large" in r.stdout, r.stdout + r.stderr
    assert (tmp_path / "mine.json").read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_concurrent_saves_are_serialised_and_each_file_is_whole(tmp_path):
    store = NetworkStore(tmp_path)
    nets = [load_network(PAPER), load_network(LEVEL1)]
    errors: list[Exception] = []

    def saver(k: int) -> None:
        try:
            for _ in range(10):
                store.save("shared.json", nets[k % 2])
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    threads = [threading.Thread(target=saver, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert load_network(tmp_path / "shared.json") in nets
    assert load_network(backup_of(tmp_path / "shared.json")) in nets
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("name", ["../escape.json", "/etc/passwd.json", "a/../../b.json", "~/x.json", ".hidden.json",
                                  "x.txt", "", "a\\..\\b.json", "nul\x00.json", 7, "a" * 300 + ".json",
                                  "é" * 130 + ".json", "a" * 240 + ".json"])
def test_names_that_leave_the_folder_or_are_not_network_files_are_refused(tmp_path, name):
    with pytest.raises(StoreError):
        NetworkStore(tmp_path / "nets").resolve(name)
    assert not (tmp_path / "escape.json").exists()


def test_a_link_out_of_the_folder_is_refused(tmp_path):
    (tmp_path / "nets").mkdir()
    (tmp_path / "nets" / "out").symlink_to(tmp_path)
    with pytest.raises(StoreError, match="leads out"):
        NetworkStore(tmp_path / "nets").resolve("out/x.json")
    assert NetworkStore(tmp_path / "nets").resolve("sub/ok.json") == (tmp_path / "nets" / "sub" / "ok.json")


@pytest.mark.parametrize("content", [None, b"", b"{not json", b'{"format": "finegrain.network", "version": 9}'])
def test_start_up_on_a_missing_empty_or_corrupt_file_uses_the_backup(tmp_path, content):
    path = tmp_path / "net.json"
    NetworkStore(tmp_path).save("net.json", load_network(LEVEL1))
    NetworkStore(tmp_path).save("net.json", load_network(PAPER))  # the backup is level 1
    if content is None:
        path.unlink()
    else:
        path.write_bytes(content)
    net, notes = load_or_recover(path)
    assert net == load_network(LEVEL1)
    assert "not loaded" in notes[0] and "backup" in notes[-1]


def test_start_up_without_a_backup_gives_an_empty_network_and_says_so(tmp_path):
    (tmp_path / "net.json").write_text("[]")
    net, notes = load_or_recover(tmp_path / "net.json")
    assert net.units == [] and "empty network" in notes[-1]
    assert load_or_recover(PAPER) == (load_network(PAPER), [])


def test_a_newer_version_is_refused_by_name_and_an_unknown_older_one_too():
    data = json.loads(PAPER.read_text())
    with pytest.raises(NetworkError, match="version 2 is newer than this finegrain reads"):
        validate_network({**data, "version": 2})
    with pytest.raises(NetworkError, match="version"):
        validate_network({**data, "version": 0})


def test_the_upgrade_path_runs_each_step_in_order(monkeypatch):
    """The extension point a version 2 will use: registered steps run in order and must land on the next
    version (shown with a step from a made-up version 0 that named ``units`` ``nodes``)."""
    data = json.loads(LEVEL1.read_text())
    old = {**{k: v for k, v in data.items() if k != "units"}, "version": 0, "nodes": data["units"]}

    def zero_to_one(d):
        d["units"] = d.pop("nodes")
        d["version"] = 1
        return d

    monkeypatch.setitem(model_io.UPGRADES, 0, zero_to_one)
    assert validate_network(old) == load_network(LEVEL1)
    monkeypatch.setitem(model_io.UPGRADES, 0, lambda d: d)  # a step that does not reach version 1
    with pytest.raises(NetworkError, match="did not produce it"):
        validate_network(old)


@pytest.mark.slow
def test_oversized_strings_and_lists_are_refused_with_their_path():
    data = json.loads(LEVEL1.read_text())
    long_label = {**data["groups"][0], "label": "x" * (MAX_TEXT + 1)}
    with pytest.raises(NetworkError, match=r"groups\[0\]\.label: String should have at most"):
        validate_network({**data, "groups": [long_label, *data["groups"][1:]]})
    with pytest.raises(NetworkError, match="units: List should have at most"):
        validate_network({**data, "units": [{"id": "u"}] * (MAX_UNITS + 1)})
