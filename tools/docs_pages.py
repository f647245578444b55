"""The generated parts of the docs: the command line's reference (from ``finegrain.cli.build_parser()``) at the
end of static/docs/cli.md and the Python API page (from the docstrings of ``finegrain.__all__``).

    python tools/docs_pages.py --write     # rewrite them
    python tools/docs_pages.py --check     # exit 1 naming the stale page (tests/test_docs.py does the same)
"""

from __future__ import annotations

import argparse
import inspect
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "static" / "docs"
CLI_MARKER = "<!-- Below: generated from finegrain.cli.build_parser() by `python tools/docs_pages.py --write`. -->"


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _actions(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    if hasattr(parser, "filled"):  # a bench's flags are added on first use
        parser.filled()
    return list(parser._actions)  # noqa: SLF001  argparse has no public list of a parser's arguments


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
    subparsers = [a for a in actions if isinstance(a, argparse._SubParsersAction)]  # noqa: SLF001  see _actions
    rows = [_flag_row(a) for a in actions if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))]  # noqa: SLF001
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

    lines = ["# The Python API", "", "<!-- Generated from the docstrings by `python tools/docs_pages.py --write`:"
             " edit the docstrings, not this page. -->", "", _doc(finegrain), ""]
    for name in finegrain.__all__:
        if name != "__version__":
            lines += _entry(name, getattr(finegrain, name))
    return "\n".join(lines).rstrip() + "\n"


def cli_page(current: str) -> str:
    """static/docs/cli.md: its written part (above the marker) and the generated reference."""
    written = current.split(CLI_MARKER, 1)[0].rstrip()
    return f"{written}\n\n{CLI_MARKER}\n\n{cli_reference()}"


def expected_pages() -> dict[Path, str]:
    cli = DOCS / "cli.md"
    return {cli: cli_page(cli.read_text()), DOCS / "python.md": python_page()}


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
            print(f"{path.relative_to(ROOT)}: stale; run python tools/docs_pages.py", file=sys.stderr)
        return 1 if stale else 0
    for path, text in expected_pages().items():
        path.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
