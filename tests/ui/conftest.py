"""The browser tests' fixtures (tests/ui/*browser*.py): one real ``serve`` per test module, and Playwright."""

from __future__ import annotations

import signal

import pytest

from .browser_server import ARTIFACTS, _serve


@pytest.fixture(scope="module")
def server(request):
    """A real ``serve`` for the tests of one module, with the module's ``SERVE_ARGS`` (default: none):
    (api port, ui port). Stopped (SIGTERM) after the module's last test."""
    proc, api, ui = _serve(*getattr(request.module, "SERVE_ARGS", ()))
    yield api, ui
    proc.send_signal(signal.SIGTERM)
    proc.wait(10)


@pytest.fixture(scope="module")
def pw():
    """Playwright's synchronous API, for the tests of one module (screenshots go to ``ARTIFACTS``)."""
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        yield p
