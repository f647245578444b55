"""The public Python API: the names of ``finegrain.__all__``, documented, light to import, and nothing imports
a top-level ``app``."""

from __future__ import annotations

import ast
import importlib.metadata
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

import finegrain as fg

ROOT = Path(__file__).resolve().parents[1]


def test_every_public_name_is_there_and_says_what_it_takes_and_returns():
    assert fg.__version__ == importlib.metadata.version("finegrain")
    for name in fg.__all__:
        if name == "__version__":
            continue
        obj = getattr(fg, name)
        assert inspect.getdoc(obj), f"finegrain.{name} has no docstring"
    assert set(fg.__all__) <= set(dir(fg))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = fg.nope  # type: ignore[attr-defined]


def test_the_one_liner_of_the_readme_runs_an_episode():
    env, controller = fg.network_episode(fg.load_network(fg.shipped_network("paper")), fg.EpisodeSettings())
    metrics = fg.run_episode(env, controller, 3)
    assert metrics["reached_goal"] and metrics["end"] == "goal"
    again = fg.run_episode(env, controller, 3)
    assert again == metrics


def test_shipped_network_names_the_shipped_ones_for_an_unknown_name():
    assert fg.shipped_network("paper_level3").name == "paper_level3.json"
    for bad in ("papr", "../pyproject", "behaviors/escape"):
        with pytest.raises(ValueError, match="shipped: compromise, paper, paper_level1, paper_level3"):
            fg.shipped_network(bad)


def test_importing_finegrain_stays_light():
    code = "import sys, finegrain; print(sorted(m for m in ('numba', 'pymunk', 'viser', 'fastapi', 'numpy') " \
           "if m in sys.modules))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"


def test_nothing_imports_a_top_level_app():
    found = []
    for folder in ("app", "tests", "examples"):
        for path in (ROOT / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                         [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
                found += [f"{path.relative_to(ROOT)}:{node.lineno} {n}" for n in names
                          if n == "app" or n.startswith("app.")]
    assert not found, "imports of app: " + ", ".join(found)


def test_no_top_level_app_is_installed():
    r = subprocess.run([sys.executable, "-c", "import importlib.util; print(importlib.util.find_spec('app'))"],
                       capture_output=True, text=True, cwd="/", check=True)
    assert r.stdout.strip() == "None"
