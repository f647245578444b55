"""``finegrain versions|study|suite``: what a user types, in a real process, against a real database."""

from __future__ import annotations

import json
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "networks" / "paper.json"
LEVEL3 = ROOT / "networks" / "paper_level3.json"


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "finegrain", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


def write_spec(tmp_path: Path, seeds: str = "0-3", **extra) -> Path:
    spec = {"name": "two versions", "networks": [str(PAPER), str(LEVEL3)], "arbitrations": ["fusion", "priority"],
            "seeds": seeds, "settings": {"max_time": 60.0}, **extra}
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(spec))
    return path


@pytest.mark.slow
def test_versions_add_list_diff_and_export(tmp_path):
    db = str(tmp_path / "f.db")
    a = json.loads(cli("versions", "add", str(PAPER), "--db", db, "--json", "--name", "shipped").stdout)["id"]
    b = json.loads(cli("versions", "add", str(LEVEL3), "--db", db, "--json", "--parent", a).stdout)["id"]
    listed = json.loads(cli("versions", "list", "--db", db, "--json").stdout)
    assert [v["id"] for v in listed] == [b, a] and listed[0]["parent"] == a and listed[1]["names"] == ["shipped"]
    d = json.loads(cli("versions", "diff", "shipped", b[:8], "--db", db, "--json").stdout)
    assert "escape" in d["behaviors"]["added"] and not d["empty"]
    r = cli("versions", "export", "shipped", "--db", db, "--out", str(tmp_path / "out.json"))
    assert r.returncode == 0 and (tmp_path / "out.json").read_text() == PAPER.read_text()
    r = cli("versions", "show", "nope", "--db", db)
    assert r.returncode == 2 and r.stderr.strip().endswith(f"no version 'nope' in {db}")


@pytest.mark.slow
def test_a_study_runs_shows_and_exports(tmp_path):
    db = str(tmp_path / "f.db")
    r = cli("study", "run", str(write_spec(tmp_path)), "--db", db, "--workers", "2", "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert set(data) >= {"id", "status", "done", "total", "cells", "paired"} and data["done"] == data["total"] == 16
    cell = data["cells"][0]
    for key in ("network", "version", "arbitration", "scenario", "difficulty", "episodes", "reached", "success_rate",
                "success_low", "success_high", "collision_episodes", "median_time_s", "ends"):
        assert key in cell, key
    shown = cli("study", "show", data["id"][:6], "--db", db)
    assert "95 % interval" in shown.stdout and "paired arbitration" in shown.stdout
    assert cli("study", "export", data["id"], "--db", db, "--csv", str(tmp_path / "rows.csv")).returncode == 0
    assert len((tmp_path / "rows.csv").read_text().splitlines()) == 17
    assert cli("study", "export", data["id"], "--db", db, "--parquet", str(tmp_path / "rows.parquet")).returncode == 0
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "rows.parquet").num_rows == 16


@pytest.mark.parametrize("spec, message", [
    ({"seeds": "5-1"}, "seeds: '5-1': an empty range"),
    ({"networks": ["0123456789ab"]}, "no version '0123456789ab'"),
    ({"colour": 1}, "colour: Extra inputs are not permitted"),
])
def test_bad_specs_are_one_line_naming_the_field(tmp_path, spec, message):
    r = cli("study", "run", str(write_spec(tmp_path, **spec)), "--db", str(tmp_path / "f.db"))
    assert r.returncode == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_a_corrupt_database_is_named_and_not_touched(tmp_path):
    db = tmp_path / "f.db"
    db.write_bytes(b"\x00" * 100 + b"garbage")
    before = db.read_bytes()
    r = cli("study", "list", "--db", str(db))
    assert r.returncode == 2 and str(db) in r.stderr and db.read_bytes() == before


@pytest.mark.slow
def test_ctrl_c_interrupts_a_study_and_running_it_again_runs_only_the_rest(tmp_path):
    db = tmp_path / "f.db"
    spec = write_spec(tmp_path, seeds="0-39")
    proc = subprocess.Popen([sys.executable, "-m", "finegrain", "study", "run", str(spec), "--db", str(db),
                             "--workers", "1", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def rows() -> int:
        try:
            return sqlite3.connect(db).execute("SELECT count(*) FROM fg_rows").fetchone()[0]
        except sqlite3.Error:
            return 0
    deadline = time.monotonic() + 120
    while rows() < 5:
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.stderr else ""
        time.sleep(0.2)  # polls a file another process writes; the wait has its deadline above
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "run `finegrain study run" in err
    done = rows()
    assert 5 <= done < 160
    r = cli("study", "run", str(spec), "--db", str(db), "--workers", "2", "--json")
    data = json.loads(r.stdout)
    assert r.returncode == 0 and data["status"] == "done" and data["done"] == 160 and rows() == 160


@pytest.mark.slow
def test_compare_names_escape_where_level_3_parts_and_nothing_where_it_never_engages():
    r = cli("compare", str(PAPER), str(LEVEL3), "--seed", "3", "--difficulty", "hard", "--json")
    data = json.loads(r.stdout)
    assert data["first_command_difference"]["tick"] == 550 and data["flipped_by"] == "escape"
    assert {"first_pose_difference", "a", "b", "diff"} <= set(data) and "escape" in data["diff"]["behaviors"]["added"]
    quiet = cli("compare", str(PAPER), str(LEVEL3), "--seed", "0", "--difficulty", "hard")
    assert quiet.returncode == 0 and "never part" in quiet.stdout
    bad = cli("compare", str(PAPER), str(PAPER), "--seed", "0", "--level-off", "9")
    assert bad.returncode == 2 and "--level-off: level_off: 'paper' has no behavior of level 9" in bad.stderr
