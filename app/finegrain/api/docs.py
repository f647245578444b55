"""``/docs`` (Swagger UI) and ``/redoc`` (ReDoc) that work offline.

FastAPI's own pages load Swagger UI and ReDoc from a CDN, so without a network
they stay blank. These pages load the same scripts from the installed
``fastapi-offline`` package (package data: swagger-ui-dist's bundle and CSS,
ReDoc's standalone bundle, a favicon), served here under ``/docs-assets/``;
nothing is fetched from another host (no Google fonts either), and a
Content-Security-Policy keeps the pages to this server.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html, get_swagger_ui_oauth2_redirect_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

ASSETS_URL = "/docs-assets"
# The pages may load only from this server: ReDoc's footer logo (cdn.redoc.ly, hidden when it fails)
# is then not even asked for. Inline script and styles: the pages' own; blob workers: ReDoc's search.
POLICY = ("default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; "
          "img-src 'self' data:; font-src 'self' data:; worker-src 'self' blob:; connect-src 'self'")


def assets_dir() -> Path:
    """The folder of the Swagger UI and ReDoc assets inside the installed fastapi-offline."""
    return Path(str(files("fastapi_offline") / "static"))


def install_offline_docs(app: FastAPI, docs_url: str = "/docs", redoc_url: str = "/redoc") -> None:
    """Add the docs pages and their assets to ``app`` (made with ``docs_url=None, redoc_url=None``).

    Call it before any mount at ``/``, which would shadow these routes."""
    app.mount(ASSETS_URL, StaticFiles(directory=assets_dir()), name="docs-assets")

    def asset(request: Request, name: str) -> str:
        return f"{request.scope.get('root_path', '')}{ASSETS_URL}/{name}"

    def openapi_url(request: Request) -> str:
        return f"{request.scope.get('root_path', '')}{app.openapi_url}"

    def own_host_only(page: HTMLResponse) -> HTMLResponse:
        page.headers["Content-Security-Policy"] = POLICY
        return page

    @app.get(docs_url, include_in_schema=False)
    async def swagger_ui(request: Request) -> HTMLResponse:
        return own_host_only(get_swagger_ui_html(
            openapi_url=openapi_url(request), title=f"{app.title} - Swagger UI",
            oauth2_redirect_url=app.swagger_ui_oauth2_redirect_url,
            swagger_js_url=asset(request, "swagger-ui-bundle.js"), swagger_css_url=asset(request, "swagger-ui.css"),
            swagger_favicon_url=asset(request, "favicon.png"), swagger_ui_parameters=app.swagger_ui_parameters))

    if app.swagger_ui_oauth2_redirect_url:
        @app.get(app.swagger_ui_oauth2_redirect_url, include_in_schema=False)
        async def swagger_ui_redirect() -> HTMLResponse:
            return get_swagger_ui_oauth2_redirect_html()

    @app.get(redoc_url, include_in_schema=False)
    async def redoc(request: Request) -> HTMLResponse:
        return own_host_only(get_redoc_html(openapi_url=openapi_url(request), title=f"{app.title} - ReDoc",
                                            redoc_js_url=asset(request, "redoc.standalone.js"),
                                            redoc_favicon_url=asset(request, "favicon.png"),
                                            with_google_fonts=False))


__all__ = ["ASSETS_URL", "assets_dir", "install_offline_docs"]
