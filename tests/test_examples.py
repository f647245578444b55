"""Every script in examples/ runs, from a folder outside the checkout, and prints what its docstring promises."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("[0-9][0-9]_*.py"))
# The quick ones run in the fast tier; the others start pools, runtimes or several episodes.
FAST = {"01_load_and_step.py", "06_build_a_network.py", "07_gymnasium.py"}
EXPECT = {
    "01_load_and_step.py": "<- CHOSEN TURN",
    "02_one_episode.py": "priority end",
    "03_your_own_policy.py": "seed 2: hand-written",
    "04_sweep.py": "only fusion reached on seeds",
    "05_live_runtime.py": "rewound to tick 50",
    "06_build_a_network.py": "parses back equal: True",
    "07_gymnasium.py": "400 steps",
}


def test_the_examples_are_numbered_and_each_says_what_it_shows():
    assert [p.name[:2] for p in EXAMPLES] == [f"{i:02d}" for i in range(1, len(EXAMPLES) + 1)]
    assert set(EXPECT) == {p.name for p in EXAMPLES}
    for path in EXAMPLES:
        doc = ast.get_docstring(ast.parse(path.read_text()))
        assert doc and len(doc.splitlines()) >= 3, f"{path.name}: a docstring that says what it shows"
        assert 'if __name__ == "__main__":' in path.read_text(), path.name


@pytest.mark.parametrize("path", [pytest.param(p, id=p.name, marks=() if p.name in FAST else pytest.mark.slow)
                                  for p in EXAMPLES])
def test_the_example_runs(path: Path, tmp_path: Path):
    r = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    assert EXPECT[path.name] in r.stdout, r.stdout
