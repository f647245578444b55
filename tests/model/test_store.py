"""Saves leave nothing in the networks folder but networks and their backups; the save lock lives elsewhere
and is the same for every process."""

from __future__ import annotations

import fcntl
import subprocess
import sys
from pathlib import Path

import pytest

from app.model import NetworkStore, load_network
from app.model.store import lock_path

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "networks" / "paper.json"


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
from app.model.store import lock_path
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
