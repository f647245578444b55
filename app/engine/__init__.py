"""The engine: compile a network to arrays, step it, read it out. Knows no world and no screen."""

from .compile import ARBITRATIONS, CompiledNetwork, CompileError, compile_network, find_back_links
from .engine import BACKENDS, Engine, EngineError, UnitState

__all__ = ["ARBITRATIONS", "BACKENDS", "CompileError", "CompiledNetwork", "Engine", "EngineError", "UnitState",
           "compile_network", "find_back_links"]
