"""The benches' convention: every module of finegrain/bench with a command line is listed in ``BENCHES``."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import finegrain.bench
from finegrain.bench import BENCHES


def test_every_bench_module_is_in_benches_with_add_arguments_and_main():
    with_a_command = set()
    for info in pkgutil.iter_modules(finegrain.bench.__path__):
        module = importlib.import_module(f"finegrain.bench.{info.name}")
        if hasattr(module, "add_arguments") or hasattr(module, "main"):
            with_a_command.add(info.name)
            assert list(inspect.signature(module.add_arguments).parameters) == ["parser"], info.name
            assert list(inspect.signature(module.main).parameters) == ["args"], info.name
            assert module.__doc__, f"{info.name}: its docstring's first line is its line in `finegrain bench --help`"
    assert with_a_command == set(BENCHES) and len(BENCHES) == len(set(BENCHES))
