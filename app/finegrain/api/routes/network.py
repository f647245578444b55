"""The running network as a whole: export, import, save, its JSON Schema."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from finegrain.model import network_json_schema

from ..deps import IfMatch, RuntimeDep
from .models import Imported, SaveBody, Saved

router = APIRouter(prefix="/api", tags=["network"])

# PUT reads the body itself so that a file's errors keep the file's paths (``units[3].id``) and older format
# versions are upgraded, as when a file is loaded; the schema still names the model.
_NETWORK_BODY = {"requestBody": {"required": True, "content": {
    "application/json": {"schema": {"$ref": "#/components/schemas/Network"}}}}}


# GET answers the export as it is (the fields the network was given), not re-serialised through the model; the
# format's model (the one PUT takes) describes it.
_NETWORK_ANSWER: dict[int | str, dict[str, Any]] = {200: {"description": "the network file (format v1)", "content": {
    "application/json": {"schema": {"$ref": "#/components/schemas/Network"}}}}}


@router.get("/network", response_class=JSONResponse, responses=_NETWORK_ANSWER,
            summary="The running network (the export), with ETag: its revision")
def get_network(runtime: RuntimeDep) -> JSONResponse:
    data, rev = runtime.export()
    return JSONResponse(data, headers={"ETag": f'"{rev}"'})


@router.put("/network", response_model=Imported, summary="Replace the running network (import); says how long it took",
            openapi_extra=_NETWORK_BODY)
async def put_network(request: Request, runtime: RuntimeDep, expected: IfMatch) -> Imported:
    body = await request.body()
    done = await run_in_threadpool(runtime.import_network, body, expected)  # seconds for a big network
    return Imported(revision=done.revision, units=done.units, links=done.links, seconds=done.seconds,
                    read_seconds=done.read_s, install_seconds=done.install_s, message=done.message())


@router.post("/network/save", response_model=Saved,
             summary="Save the running network under the networks folder (atomic; the old file kept as .bak)",
             responses={409: {"description": "the file exists and `overwrite` is not true: nothing written"}})
def save_network(body: SaveBody, runtime: RuntimeDep):
    if not body.overwrite and runtime.store is not None and runtime.store.resolve(body.path).exists():
        return JSONResponse(status_code=409, content={"detail": [{"path": "body.overwrite", "message": (
            f"{body.path} exists: send \"overwrite\": true to replace it (the old file is kept as .bak)")}]})
    try:
        return runtime.save(body.path)
    except OSError as exc:  # the disk refused (full, read-only): the old file is as it was
        return JSONResponse(status_code=507, content={"detail": [{"path": "", "message": f"not saved: {exc}"}]})


@router.get("/schema", response_model=dict[str, Any], summary="The JSON Schema of network format v1")
def schema():
    return network_json_schema()
