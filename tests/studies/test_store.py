"""The study database: versions by id, prefix and name; safe with two processes at once; a corrupt, foreign or
read-only file is refused with its name and left exactly as it was."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from finegrain.model import load_network, network_to_data, validate_network
from finegrain.studies.store import Store, StoreError

NETWORKS = Path(__file__).resolve().parents[2] / "networks"


@pytest.fixture
def paper():
    return load_network(NETWORKS / "paper.json")


def test_versions_are_stored_once_named_and_found_by_prefix(tmp_path, paper):
    store = Store(tmp_path / "f.db")
    v1 = store.add_version(paper, "shipped")
    assert store.add_version(paper, "again").message == "shipped"  # the same network is the same version
    data = network_to_data(paper)
    data["links"][0]["weight"] = 0.5
    v2 = store.add_version(validate_network(data), "weaker", parent=v1.short, name="weak")
    assert v2.parent == v1.id and v2.names == ("weak",)
    assert store.resolve("weak") == store.resolve(v2.id[:6]) == v2.id
    assert store.network(v2.short) == validate_network(data)
    assert [v.id for v in store.versions()] == [v2.id, v1.id]
    with pytest.raises(StoreError, match=r"no version 'nope' in .*f\.db"):
        store.version("nope")
    with pytest.raises(StoreError, match="would read as a version id"):
        store.name_version(v1.id, "beef")
    assert sqlite3.connect(tmp_path / "f.db").execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_a_corrupt_or_foreign_file_is_refused_and_left_as_it_was(tmp_path, paper):
    junk = tmp_path / "junk.db"
    junk.write_bytes(b"not a database at all" * 100)
    foreign = tmp_path / "foreign.db"
    with sqlite3.connect(foreign) as c:
        c.execute("CREATE TABLE t (x)")
    torn = tmp_path / "torn.db"
    written = Store(torn)
    written.add_version(paper)
    written.close()  # its pages moved from the log into the file
    torn.write_bytes(torn.read_bytes()[:4096] + b"\xff" * 4096 + torn.read_bytes()[8192:])  # page 2: a table
    for path, why in ((junk, "not an SQLite file"), (foreign, "another program"), (torn, "corrupt")):
        before = path.read_bytes()
        with pytest.raises(StoreError, match=f"{path.name}.*({why}|corrupt)"):
            Store(path).versions()
        assert path.read_bytes() == before, path


def test_a_read_only_database_is_read_and_never_written(tmp_path, paper):
    path = tmp_path / "ro.db"
    first = Store(path)
    first.add_version(paper, "one")
    first.close()
    path.chmod(0o444)
    before = path.read_bytes()
    # root may write any file: there the store is told it is read-only, as a user's file would be found
    store = Store(path, read_only=True if os.geteuid() == 0 else None)
    assert store.read_only and len(store.versions()) == 1
    with pytest.raises(StoreError, match="read-only; nothing was written"):
        store.add_version(paper, "two")
    assert path.read_bytes() == before


def test_a_read_only_folder_is_named(tmp_path):
    with pytest.raises(StoreError, match="is a file, not a folder"):
        (tmp_path / "f").write_text("x")
        Store(tmp_path / "f" / "db.sqlite")


WRITER = """
import sys
from finegrain.studies.store import Store
s = Store(sys.argv[1])
s.create_study("other", "other", {}, 200, "test")
for i in range(200):
    s.add_row("other", {"row": i, "network": "n", "version": "v", "arbitration": "fusion", "scenario": "random",
                        "difficulty": "default", "faults": "", "seed": i, "error": ""})
"""


def test_two_processes_write_at_once(tmp_path):
    path = tmp_path / "shared.db"
    store = Store(path)
    store.create_study("mine", "mine", {}, 200, "test")
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stderr=subprocess.PIPE, text=True)
    for i in range(200):
        store.add_row("mine", {"row": i, "network": "n", "version": "v", "arbitration": "fusion",
                               "scenario": "random", "difficulty": "default", "faults": "", "seed": i, "error": ""})
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    assert store.count_rows("mine") == 200 and store.count_rows("other") == 200
    assert [r["seed"] for r in store.rows("mine", order="seed", descending=True, limit=3)] == [199, 198, 197]
