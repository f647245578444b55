"""The generated parts of the docs: the command line's reference (from ``finegrain.cli.build_parser()``) at the
end of static/docs/cli.md and the Python API page (from the docstrings of ``finegrain.__all__``).

    python -m tests.docs_pages --write     # rewrite them
    python -m tests.docs_pages --check     # exit 1 naming the stale page (tests/test_docs.py does the same)
"""

from __future__ import annotations

import argparse
import inspect
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "static" / "docs"
CLI_MARKER = "<!-- Below: generated from finegrain.cli.build_parser() by `python -m tests.docs_pages --write`. -->"


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _actions(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    if hasattr(parser, "filled"):  # a bench's flags are added on first use
        parser.filled()
    return list(parser._actions)  # argparse has no public list of a parser's arguments (tests may read it)


def _flag_row(action: argparse.Action) -> str:
    if action.option_strings:
        name = ", ".join(f"`{s}`" for s in action.option_strings)
        if action.nargs != 0:
            value = action.metavar or ("|".join(map(str, action.choices)) if action.choices else action.dest.upper())
            name += f" `{value}`"
    else:
        name = f"`{action.metavar or action.dest}`"
    help_text = (action.help or "") % {**vars(action), "default": action.default}
    return f"| {_cell(name)} | {_cell(help_text)} |"


def _command_sections(parser: argparse.ArgumentParser, path: list[str]) -> list[str]:
    out: list[str] = []
    actions = _actions(parser)
    subparsers = [a for a in actions if isinstance(a, argparse._SubParsersAction)]
    rows = [_flag_row(a) for a in actions if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))]
    if path:
        out += [f"{'#' * min(len(path) + 1, 4)} `finegrain {' '.join(path)}`", ""]
        description = (parser.description or "").strip().split("\n\n", 1)[0]
        out += [" ".join(description.split()), ""]
        if rows:
            out += ["| argument | what it is |", "| --- | --- |", *rows, ""]
    for sub in subparsers:
        for name, child in sub.choices.items():
            out += _command_sections(child, [*path, name])
    return out


def cli_reference() -> str:
    """Every command of ``finegrain`` and every flag, with its help, as Markdown."""
    from finegrain.cli import build_parser

    parser = build_parser()
    top = [_flag_row(a) for a in _actions(parser) if a.option_strings]
    lines = ["## Every command and flag", "", "`finegrain` itself:", "", "| argument | what it is |",
             "| --- | --- |", *top, ""]
    return "\n".join(lines + _command_sections(parser, [])).rstrip() + "\n"


def _doc(obj: Any) -> str:
    return inspect.cleandoc(obj.__doc__ or "(no docstring)")


def _signature(name: str, obj: Any) -> str:
    try:
        return f"{name}{inspect.signature(obj)}"
    except (TypeError, ValueError):
        return name


def _members(cls: type) -> list[str]:
    out = []
    for name, member in vars(cls).items():
        if name.startswith("_") or not (inspect.isfunction(member) or isinstance(member, property)):
            continue
        doc = (member.fget if isinstance(member, property) else member).__doc__
        first = " ".join(inspect.cleandoc(doc).split("\n\n", 1)[0].split()) if doc else ""
        shown = name if isinstance(member, property) else _signature(name, member).replace("(self, ", "(").replace(
            "(self)", "()")
        out.append(f"- `{shown}`" + (f": {first}" if first else ""))
    return out


def _entry(name: str, obj: Any) -> list[str]:
    from pydantic import BaseModel

    if inspect.ismodule(obj):
        out = [f"## `finegrain.{name}` (module)", "", _doc(obj), ""]
        models = [v for v in vars(obj).values() if isinstance(v, type) and issubclass(v, BaseModel)
                  and v.__module__ == obj.__name__ and "op" in v.model_fields]
        out += [f"- `{m.__name__}` (`\"op\": \"{m.model_fields['op'].default}\"`): "
                f"{' '.join(_doc(m).split(chr(10) * 2, 1)[0].split())}" for m in models]
        return [*out, ""]
    if isinstance(obj, type) and issubclass(obj, BaseModel):
        fields = ", ".join(f"`{f}`" for f in obj.model_fields)
        return [f"## `finegrain.{name}` (pydantic model)", "", _doc(obj), "", f"Fields: {fields}.", ""]
    kind = "class" if isinstance(obj, type) else "function"
    out = [f"## `finegrain.{name}` ({kind})", "", "```python", _signature(name, obj), "```", "", _doc(obj), ""]
    if isinstance(obj, type):
        members = _members(obj)
        out += [*members, ""] if members else []
    return out


def python_page() -> str:
    """The public Python API: every name of ``finegrain.__all__`` with its signature and docstring."""
    import finegrain

    lines = ["# The Python API", "", "<!-- Generated from the docstrings by `python -m tests.docs_pages --write`:"
             " edit the docstrings, not this page. -->", "", _doc(finegrain), ""]
    for name in finegrain.__all__:
        if name != "__version__":
            lines += _entry(name, getattr(finegrain, name))
    return "\n".join(lines).rstrip() + "\n"


def cli_page(current: str) -> str:
    """static/docs/cli.md: its written part (above the marker) and the generated reference."""
    written = current.split(CLI_MARKER, 1)[0].rstrip()
    return f"{written}\n\n{CLI_MARKER}\n\n{cli_reference()}"


STRAIGHT_AHEAD = 7  # the middle of the paper's 15 headings: 0 degrees


def _pursue_goal_by_hand(indices: list[int], follow_output: dict | None) -> dict[str, list]:
    """What the tutorial adds through the UI's forms: GRADIENT FIELD and FOLLOW GRADIENT units of ``indices``
    and their links (positions as the paper's builder places them; ``follow_output`` None: the paper's)."""
    from finegrain.build.paper import pursue_goal_fragment

    frag = pursue_goal_fragment()
    wanted = {f"{g}.{i}" for g in ("gradient_field", "follow_gradient") for i in indices}
    units = []
    for u in frag["units"]:
        if u["id"] in wanted:
            u = {k: v for k, v in u.items() if k != "tag"}  # the form's input emits its group's id
            if follow_output is not None and u["id"].startswith("follow_gradient."):
                u["output"] = follow_output
            units.append(u)
    links = [link for link in frag["links"] if link["source"] in wanted]
    return {"units": units, "links": links}


def tutorial_checkpoints() -> dict[str, dict]:
    """static/docs/tutorial/: each step's network (level 1 plus what the step added), and the fragment of
    step 4 (the other 14 headings, for "Add behavior from JSON") and the batch of edits of step 5 (FOLLOW
    GRADIENT's shape, for POST /api/edits)."""
    import json

    from finegrain.build.paper import pursue_goal_fragment
    from finegrain.resources import shipped_network

    level1 = json.loads(shipped_network("paper_level1").read_text())
    groups = [{k: v for k, v in g.items() if k != "behavior"} for g in pursue_goal_fragment()["groups"]]
    identity = {"fn": "identity"}
    others = [i for i in range(15) if i != STRAIGHT_AHEAD]

    def step(name: str, parts: list[dict[str, list]], with_groups: bool = True) -> dict:
        net = {**level1, "name": name, "groups": level1["groups"] + (groups if with_groups else []),
               "units": list(level1["units"]), "links": list(level1["links"])}
        for part in parts:
            net["units"] += part["units"]
            net["links"] += part["links"]
        return net

    one = _pursue_goal_by_hand([STRAIGHT_AHEAD], identity)
    rest = _pursue_goal_by_hand(others, identity)
    shaped = _pursue_goal_by_hand([STRAIGHT_AHEAD, *others], None)
    reshape = [{"op": "patch_unit", "unit": u["id"], "output": u["output"]} for u in shaped["units"]
               if u["id"].startswith("follow_gradient.")]
    return {
        "step-1.json": step("tutorial-step-1", [], with_groups=False),
        "step-2.json": step("tutorial-step-2", []),
        "step-3.json": step("tutorial-step-3", [one]),
        "other-headings.json": {"format": "finegrain.fragment", "version": 1, "name": "other-headings",
                                "description": "Step 4 of the tutorial: GRADIENT FIELD and FOLLOW GRADIENT of the "
                                               "14 headings besides straight ahead, and their links.", **rest},
        "step-4.json": step("tutorial-step-4", [one, rest]),
        "step-5-edits.json": {"edits": reshape},
        "step-5.json": step("tutorial-step-5", [shaped]),
    }


def expected_pages() -> dict[Path, str]:
    cli = DOCS / "cli.md"
    import json

    pages = {cli: cli_page(cli.read_text()), DOCS / "python.md": python_page()}
    for name, data in tutorial_checkpoints().items():
        pages[DOCS / "tutorial" / name] = json.dumps(data, indent=2, ensure_ascii=False) + "\n"
    return pages


def stale_pages() -> list[Path]:
    return [path for path, text in expected_pages().items() if not path.exists() or path.read_text() != text]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="write or check the generated docs pages")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--write", action="store_true", help="rewrite the generated pages")
    what.add_argument("--check", action="store_true", help="exit 1 when a generated page is stale")
    args = p.parse_args(argv)
    if args.check:
        stale = stale_pages()
        for path in stale:
            print(f"{path.relative_to(ROOT)}: stale; run python -m tests.docs_pages", file=sys.stderr)
        return 1 if stale else 0
    for path, text in expected_pages().items():
        path.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
