"""The browser tests' shared server: a real ``serve`` per test module (started fresh), stopped after it."""

from __future__ import annotations

import signal

import pytest

from .test_browser import _serve


@pytest.fixture(scope="module")
def server():
    proc, api, ui = _serve()
    yield api, ui
    proc.send_signal(signal.SIGTERM)
    proc.wait(10)
