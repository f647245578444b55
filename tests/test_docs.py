"""The docs stay true: every command in a shell block parses with the CLI's parser, every relative link and image
exists, the generated pages (command line, Python API, tutorial checkpoints) are current."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from finegrain.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "static" / "docs"
PAGES = [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]
SHELL = re.compile(r"^```(?:bash|sh|console|shell)\n(.*?)^```", flags=re.M | re.S)
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_]*(\.[a-z]+)?$")  # SPEC.toml, MY_EXPORT.json, NAME: a value to fill in

from tests import docs_pages  # noqa: E402


def finegrain_commands(text: str) -> list[str]:
    """Each line of a shell block that runs finegrain (``finegrain ...`` or ``python -m finegrain ...``, also
    after ``&&``)."""
    found = []
    for block in SHELL.findall(text):
        for line in block.splitlines():
            for part in line.removeprefix("$ ").split("&&"):
                part = part.strip()
                if part.startswith(("finegrain ", "python -m finegrain ")):
                    found.append(part)
    return found


def _cases():
    return [pytest.param(page, cmd, id=f"{page.name}: {cmd}") for page in PAGES
            for cmd in finegrain_commands(page.read_text())]


@pytest.mark.parametrize(("page", "command"), _cases())
def test_every_command_in_the_docs_parses(page, command):
    argv = shlex.split(command)
    argv = argv[3:] if argv[0] == "python" else argv[1:]
    try:
        build_parser().parse_args(argv)
    except SystemExit as exc:
        pytest.fail(f"{page.relative_to(ROOT)}: `{command}` does not parse (exit {exc.code})")
    for word in argv:
        if PLACEHOLDER.match(word) or word.startswith("-") or "/" not in word:
            continue
        assert (ROOT / word).exists(), f"{page.relative_to(ROOT)}: `{command}` names {word}, which does not exist"


def test_the_docs_have_commands_to_check():
    commands = [cmd for page in PAGES for cmd in finegrain_commands(page.read_text())]
    assert len(commands) > 10 and any(c.startswith("python -m finegrain serve") for c in commands)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_image_exists(page):
    for target in LINK.findall(page.read_text()):
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue
        path = (page.parent / target.split("#", 1)[0]).resolve()
        assert path.exists(), f"{page.relative_to(ROOT)}: {target} does not exist"
        assert ROOT in path.parents, f"{page.relative_to(ROOT)}: {target} is outside the repository"


def test_the_readme_is_short_and_keeps_the_two_commands():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    serve = "python -m pip install -e . && python -m finegrain serve"
    test = 'python -m pip install -e ".[test]" && ruff check && mypy && python -m pytest -q -m "slow or not slow"'
    assert serve in readme and test in readme
    assert readme.index(test) < readme.index("python -m pytest -q`"), "the install-and-test command comes first"
    assert test in (ROOT / ".ci" / "run").read_text().splitlines(), ".ci/run repeats the README's test command"
    assert "](static/docs/images/" in readme


def test_the_generated_pages_are_current():
    stale = [str(p.relative_to(ROOT)) for p in docs_pages.stale_pages()]
    assert not stale, f"stale: {stale}; run python -m tests.docs_pages --write"


def test_the_cli_page_names_every_command():
    text = (DOCS / "cli.md").read_text()
    parser = build_parser()
    commands = next(a for a in parser._actions if a.dest == "command").choices
    assert all(f"## `finegrain {name}`" in text for name in commands)
    assert "`--network` `NETWORK`" in text and "`finegrain bench engine`" in text


def test_every_page_is_in_the_index():
    index = (DOCS / "index.md").read_text()
    assert {p.name for p in DOCS.glob("*.md")} - {"index.md"} <= set(LINK.findall(index))
