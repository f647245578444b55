"""The REST API: the running network and its simulation over HTTP (FastAPI, OpenAPI at /docs).

Every route goes through the ``Runtime``'s command path; none touches the
engine or the world. Bodies are the format's pydantic models; errors are 4xx
with the path of what is wrong (422 invalid, 404 unknown, 412 stale
``If-Match``), never 500. Every mutating call returns the new revision.
"""

from __future__ import annotations

from contextlib import asynccontextmanager
from typing import Any, Callable

from fastapi import Body, FastAPI, Header, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.model import (
    Group,
    Link,
    NetworkError,
    Problem,
    StoreError,
    Unit,
    error_path,
    network_json_schema,
    validate_network,
)
from app.model.constants import SPEED_FACTOR_RANGE
from app.resources import static_dir
from app.runtime import EditError, PreconditionFailed, Runtime, SettingsError, edits

from .docs import install_offline_docs
from .security import Access, BodyLimit, Guard

STATIC = static_dir()


class Revision(BaseModel):
    revision: int


class ProblemOut(BaseModel):
    path: str
    message: str


class Problems(BaseModel):
    """Every error response: what is wrong, each with the path of the field (or header) it is about."""

    detail: list[ProblemOut]


_ERRORS = {code: {"model": Problems, "description": text} for code, text in (
    (400, "a Host header this server does not answer to"), (401, "the token is missing or wrong (off loopback)"),
    (403, "a request from another origin"), (404, "no such unit, link or behavior"),
    (412, "If-Match names a revision that is not the current one"), (413, "the body is over the size limit"),
    (422, "invalid: each problem with its path"), (507, "the save failed; the old file is as it was"))}


class SimSettings(BaseModel):
    """Run settings; every field is optional. A new seed, scenario or difficulty resets the episode."""

    model_config = ConfigDict(extra="forbid", strict=True)
    speed_factor: float | None = Field(default=None, ge=SPEED_FACTOR_RANGE[0], le=SPEED_FACTOR_RANGE[1])
    arbitration: str | None = None
    seed: int | None = None
    scenario: str | None = None
    difficulty: str | None = None


class ResetBody(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    seed: int | None = None
    scenario: str | None = None
    difficulty: str | None = None


class SaveBody(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    path: str = Field(min_length=1, max_length=255, description="a .json file name under the networks folder")


class Saved(BaseModel):
    path: str
    revision: int


class SimResult(BaseModel):
    revision: int
    playing: bool
    time_s: float
    tick: int


class SimSettingsResult(SimResult):
    speed_factor: float
    arbitration: str
    seed: int
    scenario: str
    difficulty: str


class StepBody(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    ticks: int = Field(default=1, ge=1, le=1000)


def _problems(err: NetworkError) -> list[dict[str, str]]:
    return [{"path": p.path, "message": p.message} for p in err.problems]


def _if_match(value: str | None) -> int | None:
    if value is None:
        return None
    tag = value.strip().removeprefix("W/").strip('"')
    try:
        return int(tag)
    except ValueError:
        return -1  # matches no revision: 412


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

    app = FastAPI(title="finegrain", version="0.1.0", lifespan=lifespan, responses=_ERRORS, docs_url=None,
                  redoc_url=None, description="The running behavior network (format v1) and its vehicle simulation.")
    install_offline_docs(app)  # /docs and /redoc from package data, not a CDN

    def _allowed_methods(path: str) -> list[str]:
        allowed = {m for r in app.routes if isinstance(r, APIRoute) and r.include_in_schema
                   and r.path_regex.match(path) for m in r.methods}
        return sorted(allowed)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        """Starlette answers 405 from the first route of a path: list every method the path has."""
        headers = dict(exc.headers or {})
        if exc.status_code == 405:
            headers["Allow"] = ", ".join(_allowed_methods(request.url.path))
        return JSONResponse(status_code=exc.status_code, headers=headers,
                            content={"detail": [{"path": request.url.path, "message": str(exc.detail)}]})

    @app.exception_handler(NetworkError)
    async def _invalid(request: Request, exc: NetworkError):
        return JSONResponse(status_code=422, content={"detail": _problems(exc)})

    @app.exception_handler(RequestValidationError)
    async def _invalid_body(request: Request, exc: RequestValidationError):
        return JSONResponse(status_code=422, content={"detail": [
            {"path": error_path(tuple(e["loc"])), "message": e["msg"]} for e in exc.errors()]})

    @app.exception_handler(EditError)
    async def _missing(request: Request, exc: EditError):
        return JSONResponse(status_code=404, content={"detail": [{"path": request.url.path, "message": str(exc)}]})

    @app.exception_handler(PreconditionFailed)
    async def _stale(request: Request, exc: PreconditionFailed):
        return JSONResponse(status_code=412, content={"detail": [{"path": "If-Match", "message": str(exc)}]})

    @app.exception_handler(StoreError)
    async def _bad_path(request: Request, exc: StoreError):
        return JSONResponse(status_code=422, content={"detail": [{"path": f"body.{exc.path}", "message": str(exc)}]})

    @app.exception_handler(ValueError)
    async def _bad_value(request: Request, exc: ValueError):  # SettingsError, NetworkMismatch
        return JSONResponse(status_code=422, content={"detail": [{"path": "", "message": str(exc)}]})

    def edit(change, if_match: str | None = None) -> Revision:
        return Revision(revision=runtime.edit(change, _if_match(if_match)))

    # --- the network -----------------------------------------------------------------------

    @app.get("/api/network", summary="The running network (the export), with ETag: its revision")
    def get_network():
        data, rev = runtime.export()
        return JSONResponse(data, headers={"ETag": f'"{rev}"'})

    @app.put("/api/network", response_model=Revision, summary="Replace the running network (import)")
    def put_network(body: dict[str, Any] = Body(...), if_match: str | None = Header(default=None)):
        new = validate_network(body)
        return edit(lambda net: new, if_match)

    @app.post("/api/network/save", response_model=Saved,
              summary="Save the running network under the networks folder (atomic; the old file kept as .bak)")
    def save_network(body: SaveBody):
        try:
            return runtime.save(body.path)
        except OSError as exc:  # the disk refused (full, read-only): the old file is as it was
            return JSONResponse(status_code=507, content={"detail": [{"path": "", "message": f"not saved: {exc}"}]})

    @app.post("/api/units", response_model=Revision, summary="Add a unit")
    def add_unit(unit: Unit, if_match: str | None = Header(default=None)):
        return edit(lambda net: edits.add(net, "units", unit.model_dump(mode="json", exclude_unset=True)), if_match)

    @app.patch("/api/units/{unit_id}", response_model=Revision, summary="Change a unit (null removes a field)")
    def patch_unit(unit_id: str, fields: dict[str, Any] = Body(...), if_match: str | None = Header(default=None)):
        return edit(lambda net: edits.patch_unit(net, unit_id, fields), if_match)

    @app.delete("/api/units/{unit_id}", response_model=Revision, summary="Remove a unit and its links")
    def delete_unit(unit_id: str, if_match: str | None = Header(default=None)):
        return edit(lambda net: edits.delete_unit(net, unit_id), if_match)

    @app.post("/api/links", response_model=Revision, summary="Add a link")
    def add_link(link: Link, if_match: str | None = Header(default=None)):
        return edit(lambda net: edits.add(net, "links", link.model_dump(mode="json", exclude_unset=True)), if_match)

    @app.patch("/api/links/{source}/{target}", response_model=Revision, summary="Change a link")
    def patch_link(source: str, target: str, fields: dict[str, Any] = Body(...),
                   if_match: str | None = Header(default=None)):
        return edit(lambda net: edits.patch_link(net, source, target, fields), if_match)

    @app.delete("/api/links/{source}/{target}", response_model=Revision, summary="Remove a link")
    def delete_link(source: str, target: str, if_match: str | None = Header(default=None)):
        return edit(lambda net: edits.delete_link(net, source, target), if_match)

    @app.post("/api/groups", response_model=Revision, summary="Add a group")
    def add_group(group: Group, if_match: str | None = Header(default=None)):
        return edit(lambda net: edits.add(net, "groups", group.model_dump(mode="json", exclude_unset=True)), if_match)

    @app.post("/api/behaviors", response_model=Revision,
              summary='Add a behavior: {"template": "pursue_goal", "params": {...}} or a fragment '
                      '{"behaviors", "groups", "units", "links"} to merge in')
    def add_behavior(body: dict[str, Any] = Body(...), if_match: str | None = Header(default=None)):
        if "template" in body:
            extra = sorted(set(body) - {"template", "params"})
            if extra:
                raise NetworkError([Problem(extra[0], "unknown field (a template takes template, params)")])
            template, params = body["template"], body.get("params", {})
            if not isinstance(template, str) or not isinstance(params, dict):
                raise NetworkError([Problem("template", "expected a template name and a params object")])
            return edit(lambda net: edits.add_template(net, template, params), if_match)
        return edit(lambda net: edits.add_fragment(net, body), if_match)

    @app.patch("/api/behaviors/{behavior_id}", response_model=Revision,
               summary='Change a behavior, e.g. {"enabled": false} to switch it off')
    def patch_behavior(behavior_id: str, fields: dict[str, Any] = Body(...),
                       if_match: str | None = Header(default=None)):
        return edit(lambda net: edits.patch_behavior(net, behavior_id, fields), if_match)

    @app.post("/api/undo", response_model=Revision, summary="Undo the last edit")
    def undo():
        return Revision(revision=runtime.undo())

    @app.post("/api/redo", response_model=Revision, summary="Redo the last undone edit")
    def redo():
        return Revision(revision=runtime.redo())

    @app.get("/api/ui", summary="Where the live UI (viser) is served")
    def ui():
        return {"url": ui_url}

    @app.get("/api/schema", summary="The JSON Schema of network format v1")
    def schema():
        return network_json_schema()

    # --- the simulation ------------------------------------------------------------------------

    @app.get("/api/state", summary="The latest snapshot: time, units, tags, vehicle, VMT, metrics, revision")
    def state():
        return runtime.snapshot().as_dict()

    def sim_result() -> dict[str, Any]:
        s = runtime.snapshot()
        return {"revision": s.revision, "playing": s.playing, "time_s": s.time_s, "tick": s.tick}

    @app.post("/api/sim/play", response_model=SimResult)
    def play():
        runtime.play()
        return sim_result()

    @app.post("/api/sim/pause", response_model=SimResult)
    def pause():
        runtime.pause()
        return sim_result()

    @app.post("/api/sim/step", response_model=SimResult, summary="Pause and run control ticks (default 1)")
    def step(body: StepBody | None = None):
        runtime.single_step((body or StepBody()).ticks)
        return sim_result()

    @app.post("/api/sim/reset", response_model=SimResult, summary="Reset the episode (optionally another seed, scenario, difficulty)")
    def reset(body: ResetBody | None = None):
        b = body or ResetBody()
        runtime.reset(b.seed, b.scenario, b.difficulty)
        return sim_result()

    @app.put("/api/sim/settings", response_model=SimSettingsResult, summary="Speed factor (0.1-10), arbitration, seed, scenario, difficulty")
    def settings(body: SimSettings):
        out = runtime.settings(**body.model_dump(exclude_none=True))
        return {**sim_result(), **out}

    @app.api_route("/api/{rest:path}", methods=["GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"],
                   include_in_schema=False)
    def no_such_operation(request: Request, rest: str):
        """Below /api/, an unknown path is 404 and a known path with another method 405 (not a static file)."""
        if _allowed_methods(request.url.path):
            raise StarletteHTTPException(status_code=405)
        raise StarletteHTTPException(status_code=404)

    if STATIC.is_dir():
        app.mount("/", StaticFiles(directory=STATIC, html=True), name="static")
    app.add_middleware(BodyLimit, max_bytes=access.max_body_bytes)
    app.add_middleware(Guard, access=access)  # outermost: nothing runs for a refused request
    return app


__all__ = ["create_app", "SettingsError"]
