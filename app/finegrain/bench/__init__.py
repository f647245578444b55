"""Benchmarks behind ``python -m app bench ...``."""
