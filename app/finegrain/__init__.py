"""Finegrain: fine-grained behavior networks for mobile robot control (Rosenblatt & Payton, 1989).

The public Python API is the names in ``__all__``, imported from here::

    import finegrain as fg
    env, controller = fg.network_episode(fg.load_network(fg.shipped_network("paper")), fg.EpisodeSettings())
    print(fg.run_episode(env, controller, seed=3))

Everything else (``finegrain.engine``, ``finegrain.sim``, ...) is the implementation, free to change. The names
are loaded on first use, so ``import finegrain`` (and the command line's start) stays light.
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

try:
    __version__ = version("finegrain")
except PackageNotFoundError:  # a source tree on the path without an install
    __version__ = "0+unknown"

# name -> the module that defines it
_PUBLIC = {
    "load_network": "finegrain.model.io",
    "parse_network": "finegrain.model.io",
    "dump_network": "finegrain.model.io",
    "NetworkError": "finegrain.model.io",
    "Network": "finegrain.model.schema",
    "Engine": "finegrain.engine.engine",
    "EpisodeSettings": "finegrain.sim.episode",
    "run_episode": "finegrain.sim.episode",
    "VehicleEnv": "finegrain.sim.env",
    "NetworkController": "finegrain.sim.controller",
    "network_episode": "finegrain.sim.controller",
    "shipped_network": "finegrain.resources",
    "NetworkBuilder": "finegrain.build.builder",
    "Runtime": "finegrain.runtime.runtime",
    "edits": "finegrain.runtime",
}

__all__ = ["__version__", *_PUBLIC]

if TYPE_CHECKING:
    from finegrain.build.builder import NetworkBuilder as NetworkBuilder
    from finegrain.engine.engine import Engine as Engine
    from finegrain.model.io import NetworkError as NetworkError
    from finegrain.model.io import dump_network as dump_network
    from finegrain.model.io import load_network as load_network
    from finegrain.model.io import parse_network as parse_network
    from finegrain.model.schema import Network as Network
    from finegrain.resources import shipped_network as shipped_network
    from finegrain.runtime import edits as edits
    from finegrain.runtime.runtime import Runtime as Runtime
    from finegrain.sim.controller import NetworkController as NetworkController
    from finegrain.sim.controller import network_episode as network_episode
    from finegrain.sim.env import VehicleEnv as VehicleEnv
    from finegrain.sim.episode import EpisodeSettings as EpisodeSettings
    from finegrain.sim.episode import run_episode as run_episode


def __getattr__(name: str) -> Any:
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'finegrain' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value  # once: later reads skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
