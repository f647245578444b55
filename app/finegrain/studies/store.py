"""The one SQLite file that keeps versions, studies and their rows (and later suites and tuning trials).

One seam, as optuna's storage: everything that persists goes through ``Store``. WAL mode and a busy timeout make
it safe with the server and the command line open at once; each thread gets its own connection. A file that is
not ours, or is corrupt, is refused with an error naming it and is never written; a read-only one can be read.
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from finegrain.model import Network, dump_network, parse_network
from finegrain.resources import saves_dir

from .versions import Version, version_id

APPLICATION_ID = 0x46475244  # "FGRD": marks the file as ours
SCHEMA = 1
DB_NAME = "finegrain.db"
_HEADER = b"SQLite format 3\x00"

_TABLES = """
CREATE TABLE IF NOT EXISTS fg_versions (
    id TEXT PRIMARY KEY, parent TEXT, message TEXT NOT NULL, created REAL NOT NULL, network TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS fg_version_names (name TEXT PRIMARY KEY, version TEXT NOT NULL REFERENCES fg_versions(id));
CREATE TABLE IF NOT EXISTS fg_studies (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, spec TEXT NOT NULL, status TEXT NOT NULL, total INTEGER NOT NULL,
    created REAL NOT NULL, updated REAL NOT NULL, error TEXT, package_version TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS fg_rows (
    study TEXT NOT NULL REFERENCES fg_studies(id), row INTEGER NOT NULL, network TEXT NOT NULL,
    version TEXT NOT NULL, arbitration TEXT NOT NULL, scenario TEXT NOT NULL, difficulty TEXT NOT NULL,
    faults TEXT NOT NULL, seed INTEGER NOT NULL, reached_goal INTEGER, collisions INTEGER, time_s REAL,
    path_length_m REAL, end_reason TEXT, stuck_reason TEXT, longest_standstill_s REAL, failure_tick INTEGER,
    error TEXT NOT NULL, data TEXT NOT NULL, PRIMARY KEY (study, row));
CREATE INDEX IF NOT EXISTS fg_rows_by_end ON fg_rows (study, end_reason);
CREATE TABLE IF NOT EXISTS fg_suites (name TEXT PRIMARY KEY, data TEXT NOT NULL, updated REAL NOT NULL);
"""
ROW_COLUMNS = ("row", "network", "version", "arbitration", "scenario", "difficulty", "faults", "seed",
               "reached_goal", "collisions", "time_s", "path_length_m", "end", "stuck_reason",
               "longest_standstill_s", "failure_tick", "error")
_SORTABLE = {c: ("end_reason" if c == "end" else c) for c in ROW_COLUMNS}


class StoreError(Exception):
    """The database cannot be used as asked; the message names the file (and the version or study)."""


class NotInStore(StoreError, LookupError):
    """No such version, study or row in the database (the REST API's 404)."""


class StoreReadOnly(StoreError):
    """A write to a database that can only be read (the REST API's 409); nothing was written."""


def default_path() -> Path:
    """The database beside the networks folder (``./finegrain.db`` in a checkout)."""
    return saves_dir().parent / DB_NAME


class Store:
    """Versions, studies and rows in one SQLite file. ``Store(path)`` creates the file if it is missing."""

    def __init__(self, path: str | Path | None = None, read_only: bool | None = None):
        """``read_only``: open it for reading only (None: when the file or its folder cannot be written)."""
        self.path = Path(path) if path is not None else default_path()
        self._local = threading.local()
        self.read_only = bool(read_only)
        self._check_file()
        if read_only is not None:
            self.read_only = read_only
        self._connect()

    # --- opening ----------------------------------------------------------------------------------

    def _check_file(self) -> None:
        p = self.path
        if p.is_dir():
            raise StoreError(f"{p}: is a folder, not a database file")
        if p.exists():
            with p.open("rb") as f:
                head = f.read(16)
            if head and head != _HEADER:
                raise StoreError(f"{p}: not a Finegrain database (not an SQLite file); it was left as it is")
            self.read_only = not os.access(p, os.W_OK) or not os.access(p.parent, os.W_OK)
        elif self.read_only:
            raise StoreError(f"{p}: no such database")
        else:
            parent = p.parent
            if parent.exists() and not parent.is_dir():
                raise StoreError(f"{p}: {parent} is a file, not a folder")
            try:
                parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise StoreError(f"{p}: cannot make its folder: {exc.strerror or exc}") from None
            if not os.access(parent, os.W_OK):
                raise StoreError(f"{p}: cannot create the database: {parent} is read-only")

    def _connect(self) -> sqlite3.Connection:
        conn = getattr(self._local, "conn", None)
        if conn is not None:
            return conn
        try:
            if self.read_only:
                conn = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True, timeout=30)
            else:
                conn = sqlite3.connect(self.path, timeout=30)
            conn.row_factory = sqlite3.Row
            self._check_schema(conn)
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: the database is corrupt or not ours ({exc}); it was left as it is") \
                from None
        self._local.conn = conn
        return conn

    def _check_schema(self, conn: sqlite3.Connection) -> None:
        if conn.execute("PRAGMA quick_check").fetchone()[0] != "ok":
            raise sqlite3.DatabaseError("quick_check failed")
        app_id = conn.execute("PRAGMA application_id").fetchone()[0]
        tables = conn.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]
        if app_id == 0 and tables:
            raise sqlite3.DatabaseError("an SQLite database of another program")
        if app_id not in (0, APPLICATION_ID):
            raise sqlite3.DatabaseError(f"application id {app_id:#x} is not Finegrain's")
        schema = conn.execute("PRAGMA user_version").fetchone()[0]
        if schema > SCHEMA:
            raise sqlite3.DatabaseError(f"schema {schema} is newer than this Finegrain's ({SCHEMA})")
        if self.read_only:
            return
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA foreign_keys=ON")
        if app_id == 0:
            with conn:
                conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
                conn.execute(f"PRAGMA user_version = {SCHEMA}")
        conn.executescript(_TABLES)

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        if self.read_only:
            raise StoreReadOnly(f"{self.path}: the database is read-only; nothing was written")
        conn = self._connect()
        try:
            with conn:
                yield conn
        except sqlite3.OperationalError as exc:
            raise StoreError(f"{self.path}: cannot write: {exc}; nothing was written") from None

    def _read(self, sql: str, args: Sequence[Any] = ()) -> list[sqlite3.Row]:
        return self._connect().execute(sql, args).fetchall()

    def close(self) -> None:
        conn = getattr(self._local, "conn", None)
        if conn is not None:
            conn.close()
            self._local.conn = None

    # --- versions ---------------------------------------------------------------------------------

    def add_version(self, network: Network, message: str = "", parent: str | None = None,
                    name: str | None = None) -> Version:
        """Store ``network`` (once: the same network is the same version) and return it; ``name`` names it."""
        vid = version_id(network)
        if parent is not None:
            parent = self.resolve(parent)
        with self._write() as conn:
            conn.execute("INSERT OR IGNORE INTO fg_versions VALUES (?, ?, ?, ?, ?)",
                         (vid, parent if parent != vid else None, message, time.time(), dump_network(network)))
            if name is not None:
                self._name(conn, vid, name)
        return self.version(vid)

    def name_version(self, ref: str, name: str) -> Version:
        """Give the version ``ref`` the name ``name`` (a name moves to the version last given it)."""
        vid = self.resolve(ref)
        with self._write() as conn:
            self._name(conn, vid, name)
        return self.version(vid)

    @staticmethod
    def _name(conn: sqlite3.Connection, vid: str, name: str) -> None:
        if not name or len(name) > 100 or name != name.strip() or any(c in name for c in "/\\\n"):
            raise StoreError(f"version name {name!r}: 1-100 characters, no slashes, no surrounding spaces")
        if all(c in "0123456789abcdef" for c in name) and len(name) >= 4:
            raise StoreError(f"version name {name!r}: it would read as a version id; choose another")
        conn.execute("INSERT OR REPLACE INTO fg_version_names VALUES (?, ?)", (name, vid))

    def resolve(self, ref: str) -> str:
        """The full id of the version ``ref``: a name, a full id or a unique prefix of at least 4 hex digits."""
        named = self._read("SELECT version FROM fg_version_names WHERE name = ?", (ref,))
        if named:
            return named[0]["version"]
        if len(ref) >= 4 and all(c in "0123456789abcdef" for c in ref):
            found = self._read("SELECT id FROM fg_versions WHERE id LIKE ? LIMIT 2", (ref + "%",))
            if len(found) == 1:
                return found[0]["id"]
            if len(found) > 1:
                raise StoreError(f"version {ref!r}: more than one version starts so; give more digits")
        raise NotInStore(f"no version {ref!r} in {self.path}")

    def version(self, ref: str) -> Version:
        vid = self.resolve(ref)
        row = self._read("SELECT id, parent, message, created FROM fg_versions WHERE id = ?", (vid,))[0]
        names = tuple(r["name"] for r in self._read("SELECT name FROM fg_version_names WHERE version = ? ORDER BY name",
                                                    (vid,)))
        return Version(row["id"], row["parent"], row["message"], row["created"], names)

    def network(self, ref: str) -> Network:
        return parse_network(self.network_text(ref))

    def network_text(self, ref: str) -> str:
        return self._read("SELECT network FROM fg_versions WHERE id = ?", (self.resolve(ref),))[0]["network"]

    def versions(self) -> list[Version]:
        """Every version, newest first."""
        names: dict[str, list[str]] = {}
        for r in self._read("SELECT name, version FROM fg_version_names ORDER BY name"):
            names.setdefault(r["version"], []).append(r["name"])
        return [Version(r["id"], r["parent"], r["message"], r["created"], tuple(names.get(r["id"], ())))
                for r in self._read("SELECT id, parent, message, created FROM fg_versions ORDER BY created DESC, id")]

    # --- studies ----------------------------------------------------------------------------------

    def create_study(self, study_id: str, name: str, spec: dict[str, Any], total: int, package_version: str) -> bool:
        """Record a study (queued) unless it is already there; True when it is new."""
        now = time.time()
        with self._write() as conn:
            cur = conn.execute("INSERT OR IGNORE INTO fg_studies VALUES (?, ?, ?, 'queued', ?, ?, ?, NULL, ?)",
                               (study_id, name, json.dumps(spec, sort_keys=True), total, now, now, package_version))
            return cur.rowcount == 1

    def set_status(self, study_id: str, status: str, error: str | None = None) -> None:
        with self._write() as conn:
            conn.execute("UPDATE fg_studies SET status = ?, error = ?, updated = ? WHERE id = ?",
                         (status, error, time.time(), study_id))

    def study(self, study_id: str) -> dict[str, Any]:
        found = self._read("SELECT * FROM fg_studies WHERE id = ?", (study_id,))
        if not found and len(study_id) >= 4:
            found = self._read("SELECT * FROM fg_studies WHERE id LIKE ? LIMIT 2", (study_id + "%",))
            if len(found) > 1:
                raise StoreError(f"study {study_id!r}: more than one study starts so; give more digits")
        if not found:
            raise NotInStore(f"no study {study_id!r} in {self.path}")
        r = found[0]
        done = self._read("SELECT count(*) AS n FROM fg_rows WHERE study = ?", (r["id"],))[0]["n"]
        return {"id": r["id"], "name": r["name"], "spec": json.loads(r["spec"]), "status": r["status"],
                "total": r["total"], "done": done, "created": r["created"], "updated": r["updated"],
                "error": r["error"], "package_version": r["package_version"]}

    def studies(self) -> list[dict[str, Any]]:
        """Every study, newest first, with its count of rows done."""
        return [{"id": r["id"], "name": r["name"], "status": r["status"], "total": r["total"], "done": r["done"],
                 "created": r["created"]}
                for r in self._read("SELECT s.*, (SELECT count(*) FROM fg_rows WHERE study = s.id) AS done "
                                    "FROM fg_studies s ORDER BY created DESC")]

    def add_row(self, study_id: str, row: dict[str, Any]) -> None:
        """Write one finished episode's row (its metrics and all that replays it), as it ends."""
        values = [row.get(c) for c in ROW_COLUMNS]
        with self._write() as conn:
            conn.execute(f"INSERT OR REPLACE INTO fg_rows (study, {', '.join(_SORTABLE[c] for c in ROW_COLUMNS)}, "
                         f"data) VALUES (?, {', '.join('?' for _ in ROW_COLUMNS)}, ?)",
                         (study_id, *values, json.dumps(row, sort_keys=True, allow_nan=False)))
            conn.execute("UPDATE fg_studies SET updated = ? WHERE id = ?", (time.time(), study_id))

    def done_rows(self, study_id: str) -> set[int]:
        """The rows already written without an error (a resumed study runs the others)."""
        return {r["row"] for r in self._read("SELECT row FROM fg_rows WHERE study = ? AND error = ''", (study_id,))}

    def rows(self, study_id: str, end: str | None = None, order: str = "row", descending: bool = False,
             offset: int = 0, limit: int | None = None) -> list[dict[str, Any]]:
        """The study's rows, whole, filtered by ``end`` and sorted by any row column."""
        if order not in _SORTABLE:
            raise StoreError(f"rows: cannot sort by {order!r} (one of {', '.join(ROW_COLUMNS)})")
        sql = "SELECT data FROM fg_rows WHERE study = ?"
        args: list[Any] = [study_id]
        if end is not None:
            sql += " AND end_reason = ?"
            args.append(end)
        sql += f" ORDER BY {_SORTABLE[order]} {'DESC' if descending else 'ASC'}, row LIMIT ? OFFSET ?"
        args += [-1 if limit is None else limit, offset]
        return [json.loads(r["data"]) for r in self._read(sql, args)]

    def count_rows(self, study_id: str, end: str | None = None) -> int:
        if end is None:
            return self._read("SELECT count(*) AS n FROM fg_rows WHERE study = ?", (study_id,))[0]["n"]
        return self._read("SELECT count(*) AS n FROM fg_rows WHERE study = ? AND end_reason = ?",
                          (study_id, end))[0]["n"]

    def row(self, study_id: str, n: int) -> dict[str, Any]:
        found = self._read("SELECT data FROM fg_rows WHERE study = ? AND row = ?", (study_id, n))
        if not found:
            raise NotInStore(f"study {study_id}: no row {n}")
        return json.loads(found[0]["data"])

    # --- suites -----------------------------------------------------------------------------------

    def put_suite(self, name: str, data: dict[str, Any]) -> None:
        with self._write() as conn:
            conn.execute("INSERT OR REPLACE INTO fg_suites VALUES (?, ?, ?)", (name, json.dumps(data), time.time()))

    def suite_data(self, name: str) -> dict[str, Any] | None:
        found = self._read("SELECT data FROM fg_suites WHERE name = ?", (name,))
        return json.loads(found[0]["data"]) if found else None

    def suite_names(self) -> list[str]:
        return [r["name"] for r in self._read("SELECT name FROM fg_suites ORDER BY name")]
