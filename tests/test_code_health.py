"""Code health: no function in app/finegrain longer than 80 lines, unless its def line says why.

The marker is a comment on the line of the ``def`` (its first line, when the signature runs over several):
``# long: <reason>``, e.g. ``def _scan(...):  # long: one compiled pass; split, it read links 8 % slower``.
"""

from __future__ import annotations

import ast
from pathlib import Path

APP = Path(__file__).resolve().parents[1] / "app" / "finegrain"
MAX_LINES = 80
MARKER = "# long: "


def long_functions(root: Path = APP, max_lines: int = MAX_LINES) -> list[str]:
    """``path:line name (n lines)`` of every function (methods and nested ones too) over ``max_lines`` lines,
    from its def line to its last, whose def line has no ``# long: reason``."""
    found = []
    for path in sorted(root.rglob("*.py")):
        text = path.read_text()
        lines = text.splitlines()
        for node in ast.walk(ast.parse(text, str(path))):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            length = node.end_lineno - node.lineno + 1
            marker = lines[node.lineno - 1].partition(MARKER)[2].strip()
            if length > max_lines and not marker:
                found.append(f"{path.relative_to(root.parent)}:{node.lineno} {node.name} ({length} lines)")
    return found


def test_no_function_is_over_80_lines_without_a_reason_on_its_def_line():
    assert long_functions() == []


def test_the_check_finds_a_long_function_and_takes_the_marker(tmp_path):
    body = "".join(f"    x{k} = {k}\n" for k in range(MAX_LINES))
    (tmp_path / "a.py").write_text(f"def too_long():\n{body}\n\ndef short():\n    return 1\n")
    method = body.replace("    ", "        ")
    (tmp_path / "b.py").write_text(f"class C:\n    def method(self):  {MARKER}a reason\n{method}")
    (tmp_path / "c.py").write_text(f"def empty_reason():  {MARKER}\n{body}")
    assert long_functions(tmp_path) == [f"{tmp_path.name}/a.py:1 too_long (81 lines)",
                                        f"{tmp_path.name}/c.py:1 empty_reason (81 lines)"]
