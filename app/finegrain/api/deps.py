"""Typed dependencies of the routes: the runtime they talk to, its studies, and the revision an ``If-Match`` names."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Header, Request
from starlette.exceptions import HTTPException as StarletteHTTPException

from finegrain.runtime import LiveStudies, Runtime


def _runtime(request: Request) -> Runtime:
    return request.app.state.runtime


def _if_match(if_match: Annotated[str | None, Header(description="the revision the edit expects (an ETag)")]
              = None) -> int | None:
    if if_match is None:
        return None
    tag = if_match.strip().removeprefix("W/").strip('"')
    try:
        return int(tag)
    except ValueError:
        return -1  # matches no revision: 412


RuntimeDep = Annotated[Runtime, Depends(_runtime)]
IfMatch = Annotated[int | None, Depends(_if_match)]


def _studies(request: Request) -> LiveStudies:
    studies = request.app.state.runtime.studies
    if studies is None:
        raise StarletteHTTPException(status_code=404, detail="this server keeps no versions or studies (no database)")
    return studies


StudiesDep = Annotated[LiveStudies, Depends(_studies)]
