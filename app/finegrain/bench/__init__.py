"""Benchmarks behind ``python -m finegrain bench ...``."""

# Benches that follow the module convention: ``add_arguments(parser)`` and ``main(args) -> int``.
BENCHES: tuple[str, ...] = ("memory",)
