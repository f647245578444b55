"""The REST API: the running network and its simulation over HTTP (FastAPI, OpenAPI at /docs).

Every route goes through the ``Runtime``'s command path; none touches the
engine or the world. Request bodies are named models (the format's objects and
the runtime's typed edits); errors are 4xx with the path of what is wrong (422
invalid, 404 unknown, 412 stale ``If-Match``), never 500. Every mutating call
returns the new revision. Routes live in ``routes/``, one router per resource.
"""

from __future__ import annotations

from contextlib import asynccontextmanager
from typing import Callable

from fastapi import FastAPI, Request
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from finegrain import __version__
from finegrain.resources import static_dir
from finegrain.runtime import Runtime, SettingsError

from . import errors
from .docs import install_offline_docs
from .routes import (
    breakpoints,
    clamps,
    compare,
    edits,
    explain,
    faults,
    guide,
    network,
    recording,
    sim,
    studies,
    versions,
)
from .security import Access, BodyLimit, Guard

STATIC = static_dir()


def create_app(runtime: Runtime, ui_url: str | None = None, on_shutdown: Callable[[], None] | None = None,
               access: Access | None = None) -> FastAPI:
    """The REST app. ``access`` says who may call it (default: loopback only, no token, 5 MB bodies)."""
    access = access or Access.for_host("127.0.0.1")

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        yield
        # uvicorn re-raises SIGINT/SIGTERM after run() returns: clean up here, not after run().
        runtime.stop()
        if on_shutdown:
            on_shutdown()

    app = FastAPI(title="finegrain", version=__version__, lifespan=lifespan, responses=errors.RESPONSES,
                  docs_url=None, redoc_url=None,
                  description="The running behavior network (format v1) and its vehicle simulation.")
    app.state.runtime, app.state.ui_url = runtime, ui_url
    install_offline_docs(app)  # /docs and /redoc from package data, not a CDN
    errors.install(app)
    routers = (network.router, edits.router, sim.router, recording.router, explain.router, clamps.router,
               faults.router, breakpoints.router, compare.router, versions.router, studies.router)
    for router in routers:
        app.include_router(router)
    app.state.routes = [route for router in routers for route in router.routes]
    app.include_router(guide.router)  # static/docs rendered at /guide/ (pages, not in the OpenAPI schema)

    @app.api_route("/api/{rest:path}", methods=["GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"],
                   include_in_schema=False)
    def no_such_operation(request: Request, rest: str):
        """Below /api/, an unknown path is 404 and a known path with another method 405 (not a static file)."""
        if errors.allowed_methods(app, request.url.path):
            raise StarletteHTTPException(status_code=405)
        raise StarletteHTTPException(status_code=404)

    if STATIC.is_dir():
        app.mount("/", StaticFiles(directory=STATIC, html=True), name="static")
    app.add_middleware(BodyLimit, max_bytes=access.max_body_bytes)
    app.add_middleware(Guard, access=access)  # outermost: nothing runs for a refused request
    return app


__all__ = ["create_app", "SettingsError"]
