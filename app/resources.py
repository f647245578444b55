"""Where the shipped files are: ``static/`` (landing page, JSON Schema, docs) and ``networks/``.

Imports nothing of ours, so every room may use it. In a checkout (or an editable
install) these are the repository's top-level folders.
"""

from __future__ import annotations

from pathlib import Path

_ROOT = Path(__file__).resolve().parent.parent


def static_dir() -> Path:
    return _ROOT / "static"


def networks_dir() -> Path:
    return _ROOT / "networks"


def default_network() -> Path:
    """The network ``serve``, ``run`` and the benches start from when none is named."""
    return networks_dir() / "paper.json"
