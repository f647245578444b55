"""The network files shipped in ``networks/``, generated from code (``finegrain networks build``)."""

from __future__ import annotations

from pathlib import Path

from finegrain.model import dump_fragment, dump_network, validate_model
from finegrain.model.schema import Fragment
from finegrain.resources import networks_dir

from .paper import compromise, escape_fragment, paper, paper_level1, paper_level3, pursue_goal_fragment

NETWORKS_DIR = networks_dir()


def shipped_files() -> dict[str, str]:
    """Relative path under networks/ -> the exact text the code generates for it."""
    return {
        "paper_level1.json": dump_network(paper_level1()),
        "paper.json": dump_network(paper()),
        "paper_level3.json": dump_network(paper_level3()),
        "behaviors/pursue_goal.json": dump_fragment(validate_model(Fragment, pursue_goal_fragment(), what="fragment")),
        "behaviors/escape.json": dump_fragment(validate_model(Fragment, escape_fragment(), what="fragment")),
        "compromise.json": dump_network(compromise()),
    }


def stale_files(root: Path = NETWORKS_DIR, files: dict[str, str] | None = None) -> list[str]:
    """The shipped files (or those of ``files``, some of ``shipped_files()``) that differ from what the code
    generates (or are missing)."""
    return [rel for rel, text in (shipped_files() if files is None else files).items()
            if not (root / rel).exists() or (root / rel).read_text() != text]


def write_files(root: Path = NETWORKS_DIR, files: dict[str, str] | None = None) -> list[str]:
    written = []
    for rel, text in (shipped_files() if files is None else files).items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
            written.append(rel)
    return written
