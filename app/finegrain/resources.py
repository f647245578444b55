"""Where the shipped files are: ``static/`` (landing page, JSON Schema, docs) and ``networks/``, and where saves go.

Imports nothing of ours, so every room may use it. An installed package carries
both folders as package data (``finegrain/_data/``, see pyproject.toml), read with
``importlib.resources``; in a checkout (or an editable install) they are the
repository's top-level folders.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[2]  # the checkout: app/finegrain/resources.py


def _shipped(name: str) -> Path:
    packaged = files("finegrain") / "_data" / name
    if packaged.is_dir():  # an installed wheel: a real folder in site-packages
        return Path(str(packaged))
    return _ROOT / name


def static_dir() -> Path:
    return _shipped("static")


def networks_dir() -> Path:
    """The shipped networks (read them; save elsewhere: ``saves_dir``)."""
    return _shipped("networks")


def shipped_networks() -> tuple[str, ...]:
    """The names of the shipped networks (``networks/NAME.json``), sorted."""
    return tuple(sorted(p.stem for p in networks_dir().glob("*.json")))


def shipped_network(name: str) -> Path:
    """The path of the shipped network ``name`` (``"paper"``, ``"paper_level1"``, ``"paper_level3"``,
    ``"compromise"``); raises ``ValueError`` naming the shipped ones for any other name."""
    path = networks_dir() / f"{name}.json"
    if not isinstance(name, str) or "/" in name or not path.is_file():
        raise ValueError(f"shipped_network: no shipped network {name!r}; shipped: {', '.join(shipped_networks())}")
    return path


def default_network() -> Path:
    """The network ``serve``, ``run`` and the benches start from when none is named."""
    return networks_dir() / "paper.json"


def saves_dir() -> Path:
    """Where saves and autosaves go by default: ``./networks`` when the current folder has one (a checkout, a
    project of the user's), else the user's data folder (``$XDG_DATA_HOME/finegrain/networks``)."""
    here = Path.cwd() / "networks"
    if here.is_dir():
        return here
    data_home = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(data_home) / "finegrain" / "networks"
