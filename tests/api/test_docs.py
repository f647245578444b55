"""/docs and /redoc render in a real browser that may reach no other host (the network cable unplugged);
the landing page opens the format's documentation."""

from __future__ import annotations

import threading
from pathlib import Path
from urllib.parse import urlsplit

import pytest
import uvicorn

from finegrain.api.app import create_app
from finegrain.api.docs import assets_dir
from finegrain.bench.clients import free_port
from finegrain.model import NetworkStore, load_network
from finegrain.runtime import Runtime
from tests.waiting import until

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run"]


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    rt = Runtime(load_network(PAPER), playing=False, store=NetworkStore(tmp_path_factory.mktemp("saves"))).start()
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(create_app(rt), host="127.0.0.1", port=port, log_level="warning",
                                           lifespan="off"))
    threading.Thread(target=server.run, daemon=True).start()
    assert until(lambda: server.started)
    yield port
    server.should_exit = True
    rt.stop()


def test_the_assets_are_package_data():
    assert {"swagger-ui-bundle.js", "swagger-ui.css", "redoc.standalone.js"} <= {p.name for p in assets_dir().iterdir()}


def test_the_pages_name_no_other_host(api):
    import httpx

    for page in ("/docs", "/redoc"):
        html = httpx.get(f"http://127.0.0.1:{api}{page}").text
        assert "cdn.jsdelivr.net" not in html and "fonts.googleapis" not in html and "/docs-assets/" in html
    r = httpx.get(f"http://127.0.0.1:{api}/docs-assets/swagger-ui-bundle.js")
    assert r.status_code == 200 and "SwaggerUIBundle" in r.text


@pytest.mark.slow
@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="Debian chromium is not installed")
def test_docs_and_redoc_render_with_every_other_host_blocked(api):
    from playwright.sync_api import sync_playwright

    own = f"127.0.0.1:{api}"
    blocked: list[str] = []
    errors: list[str] = []

    def only_this_server(route):
        if urlsplit(route.request.url).netloc == own:
            route.continue_()
        else:
            blocked.append(route.request.url)
            route.abort("internetdisconnected")

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        try:
            page = browser.new_page()
            page.route("**/*", only_this_server)
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.on("console", lambda msg: msg.type == "error" and errors.append(msg.text))
            page.goto(f"http://{own}/docs")
            # An operation block of Swagger UI, drawn from our OpenAPI schema.
            op = page.locator(".opblock-summary-path", has_text="/api/network").first
            op.wait_for(state="visible", timeout=30000)
            assert page.locator(".opblock").count() > 10
            page.goto(f"http://{own}/redoc")
            # An operation's heading in ReDoc's content (its menu entry sits folded under its tag).
            page.locator("h2", has_text="Reset the episode").first.wait_for(state="visible", timeout=30000)
            # The landing page's link to the format's documentation opens it as text in the browser.
            page.goto(f"http://{own}/")
            page.get_by_role("link", name="The network format, version 1").click()
            page.get_by_text("# The finegrain network format, version 1").wait_for(state="visible", timeout=10000)
        finally:
            browser.close()
    # Nothing even tried another host; the one thing the pages' policy refused is ReDoc's footer logo.
    assert blocked == []
    refused = [e for e in errors if "violates the following Content Security Policy" in e]
    assert all("https://cdn.redoc.ly/redoc/logo-mini.svg" in e for e in refused)
    assert [e for e in errors if e not in refused] == []
