"""The engine: compile a network to arrays, step it, read it out. Knows no world and no screen."""

from .compile import ARBITRATIONS, CompiledNetwork, CompileError, compile_network, find_back_links
from .engine import BACKEND_VARIABLE, BACKENDS, Engine, EngineError, UnitState, resolve_backend

__all__ = ["ARBITRATIONS", "BACKEND_VARIABLE", "BACKENDS", "CompileError", "CompiledNetwork", "Engine", "EngineError",
           "UnitState", "compile_network", "find_back_links", "resolve_backend"]
