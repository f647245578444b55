"""The engine: compile a network to arrays, step it, read it out. Knows no world and no screen."""

from .compile import ARBITRATIONS, CompiledNetwork, CompileError, compile_network, find_back_links
from .engine import Engine, EngineError, UnitState

__all__ = ["ARBITRATIONS", "CompileError", "CompiledNetwork", "Engine", "EngineError", "UnitState", "compile_network", "find_back_links"]
