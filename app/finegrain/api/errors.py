"""Every error answer of the REST API: 4xx with the path of what is wrong, never a 500 for bad input."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException

from finegrain.model import NetworkError, StoreError, error_path
from finegrain.model.io import problems_from_errors
from finegrain.runtime import EditError, NotInStore, PreconditionFailed, RecordingError, StoreReadOnly
from finegrain.runtime import StoreError as DatabaseError
from finegrain.studies.spec import SpecError


class ProblemOut(BaseModel):
    path: str
    message: str


class Problems(BaseModel):
    """Every error response: what is wrong, each with the path of the field (or header) it is about."""

    detail: list[ProblemOut]


RESPONSES: dict[int | str, dict[str, Any]] = {code: {"model": Problems, "description": text} for code, text in (
    (400, "a Host header this server does not answer to"), (401, "the token is missing or wrong (off loopback)"),
    (403, "a request from another origin"),
    (404, "no such unit, link, group, behavior, recorded tick, version, study or row"),
    (409, "the database is read-only, or refused the write; nothing was written"),
    (412, "If-Match names a revision that is not the current one"), (413, "the body is over the size limit"),
    (422, "invalid: each problem with its path"), (507, "the save failed; the old file is as it was"))}


def _answer(status: int, problems: list[tuple[str, str]], headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse(status_code=status, headers=headers,
                        content={"detail": [{"path": p, "message": m} for p, m in problems]})


def allowed_methods(app: FastAPI, path: str) -> list[str]:
    """The methods of the routes that match ``path`` (``app.state.routes``: every router's routes)."""
    return sorted({m for r in app.state.routes if isinstance(r, APIRoute) and r.include_in_schema
                   and r.path_regex.match(path) for m in (r.methods or ())})


def _body_path(loc: tuple[Any, ...]) -> str:
    """``('body', 'edits', 1, 'patch_link', 'weight')`` -> ``edits[1].weight`` (the union's tag dropped);
    a body's own fields keep their ``body.`` prefix."""
    from finegrain.runtime import BREAKPOINT_KINDS
    from finegrain.runtime.edits import EDIT_OPS

    parts = tuple(p for k, p in enumerate(loc) if not (k and isinstance(p, str) and (
        (p in EDIT_OPS and isinstance(loc[k - 1], int)) or (p in BREAKPOINT_KINDS and loc[:k] == ("body",)))))
    if parts[:2] == ("body", "edits"):
        parts = parts[1:]
    return error_path(parts)


def install(app: FastAPI) -> None:
    """The exception handlers: what each kind of refusal answers."""

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        """Starlette answers 405 from the first route of a path: list every method the path has."""
        headers = dict(exc.headers or {})
        if exc.status_code == 405:
            headers["Allow"] = ", ".join(allowed_methods(app, request.url.path))
        return _answer(exc.status_code, [(request.url.path, str(exc.detail))], headers)

    @app.exception_handler(NetworkError)
    async def _invalid(request: Request, exc: NetworkError):
        return _answer(422, [(p.path, p.message) for p in exc.problems])

    @app.exception_handler(RequestValidationError)
    async def _invalid_body(request: Request, exc: RequestValidationError):
        return _answer(422, [(p.path, p.message) for p in problems_from_errors(exc.errors(), _body_path)])

    @app.exception_handler(EditError)
    async def _missing(request: Request, exc: EditError):
        return _answer(404, [(exc.path or request.url.path, str(exc))])

    @app.exception_handler(RecordingError)
    async def _not_recorded(request: Request, exc: RecordingError):
        return _answer(404, [(request.url.path, str(exc))])

    @app.exception_handler(PreconditionFailed)
    async def _stale(request: Request, exc: PreconditionFailed):
        return _answer(412, [("If-Match", str(exc))])

    @app.exception_handler(StoreError)
    async def _bad_path(request: Request, exc: StoreError):
        return _answer(422, [(f"body.{exc.path}", str(exc))])

    @app.exception_handler(NotInStore)
    async def _not_in_database(request: Request, exc: NotInStore):
        return _answer(404, [(request.url.path, str(exc))])

    @app.exception_handler(DatabaseError)
    async def _database(request: Request, exc: DatabaseError):  # read-only, a write refused, an ambiguous prefix
        return _answer(409 if isinstance(exc, StoreReadOnly) or "cannot write" in str(exc) else 422,
                       [(request.url.path, str(exc))])

    @app.exception_handler(SpecError)
    async def _bad_spec(request: Request, exc: SpecError):
        return _answer(422, [(f"body.{p}" if p else "body", m) for p, m in exc.problems])

    @app.exception_handler(ValueError)
    async def _bad_value(request: Request, exc: ValueError):  # SettingsError, NetworkMismatch
        return _answer(422, [("", str(exc))])
