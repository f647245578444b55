"""The one-way doors between the rooms of app/: every import must be an arrow that the tree of
static/docs/architecture.md allows."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
APP = ROOT / "app" / "finegrain"


def allowed_arrows() -> dict[str, set[str] | None]:
    """From the architecture page's tree: room -> the rooms it may import (None: anything)."""
    text = (ROOT / "static" / "docs" / "architecture.md").read_text()
    block = text.split("# Architecture", 1)[1].split("```", 2)[1]
    doors: dict[str, set[str] | None] = {}
    room = None
    for line in block.splitlines():
        m = re.match(r"^  ([A-Za-z_]+)(?:/|\.py)\s", line)
        if m:
            room = m.group(1)
        if room is None:
            continue
        if "(imports nothing of ours)" in line:
            doors[room] = set()
        elif m2 := re.search(r".*->\s*(.+?)\s*$", line):
            targets = {t.strip() for t in m2.group(1).split(",")}
            doors[room] = None if targets == {"anything"} else targets
    return doors


def _room(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == "finegrain" and len(parts) > 1 else None


def imports_between_rooms() -> set[tuple[str, str, str]]:
    """(importing file, its room, the room it imports) for every import of ours in app/."""
    found = set()
    for path in APP.rglob("*.py"):
        rel = path.relative_to(APP.parent).with_suffix("")
        here = list(rel.parts)
        if here[-1] == "__init__":
            here = here[:-1]
        package = here if path.name == "__init__.py" else here[:-1]
        room = _room(".".join(here)) if len(here) > 1 else None
        if room is None:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[:len(package) - node.level + 1]
                    names = [".".join(base + ([node.module] if node.module else []))]
                else:
                    names = [node.module or ""]
            else:
                continue
            for name in names:
                target = _room(name)
                if target and target != room:
                    found.add((str(rel), room, target))
    return found


def test_the_architecture_page_names_a_door_for_every_room():
    doors = allowed_arrows()
    rooms = {p.stem if p.is_file() else p.name for p in APP.iterdir()
             if (p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").exists())) and p.stem != "__init__"}
    missing = rooms - {"__main__"} - set(doors)
    assert not missing, f"rooms missing from the tree of static/docs/architecture.md: {missing}"


def test_every_import_between_rooms_is_an_allowed_arrow():
    doors = allowed_arrows()
    bad = sorted(f"{file}: {room} -> {target}" for file, room, target in imports_between_rooms()
                 if room in doors and doors[room] is not None and target not in doors[room])
    assert not bad, "imports static/docs/architecture.md does not allow:\n" + "\n".join(bad)


def test_the_doors_that_must_stay_shut():
    doors = allowed_arrows()
    assert doors["model"] == set()
    for room in ("ui", "api"):
        assert not {"engine", "sim"} & doors[room], room
    assert "api" not in doors["ui"] and "ui" not in doors["api"]
    assert not {"sim", "runtime", "api", "ui"} & doors["engine"]
