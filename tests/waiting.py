"""Waiting in tests: on a condition, with a timeout, never a bare sleep for state to change."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def until(condition: Callable[[], T], timeout: float = 10.0, poll: float = 0.05) -> T:
    """Call ``condition`` until it returns something true or ``timeout`` seconds pass; returns its last value, so
    that ``assert until(...)`` fails on a timeout."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value or time.monotonic() >= deadline:
            return value
        time.sleep(poll)


def answers(call: Callable[[], object]) -> bool:
    """Whether ``call`` returns without an OSError (a server that does not answer yet)."""
    try:
        call()
    except OSError:
        return False
    return True
