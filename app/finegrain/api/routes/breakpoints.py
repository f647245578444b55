"""Breakpoints: the run pauses at the first tick after which one holds (``paused_by`` in the state)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body
from pydantic import BaseModel, ConfigDict

from finegrain.runtime import Breakpoint

from ..deps import RuntimeDep

router = APIRouter(prefix="/api", tags=["breakpoints"])


class BreakpointId(BaseModel):
    id: int


class ListedBreakpoint(BaseModel):
    """A breakpoint as set: its id, its kind and that kind's fields."""

    model_config = ConfigDict(extra="allow")
    id: int
    kind: str


@router.post("/breakpoints", response_model=BreakpointId,
             summary="Set a breakpoint: one of the kinds, with the fields that kind needs")
def post_breakpoint(runtime: RuntimeDep, body: Annotated[Breakpoint, Body()]):
    return {"id": runtime.add_breakpoint(body)}


@router.get("/breakpoints", response_model=list[ListedBreakpoint],
            summary="Every breakpoint, each with its id and fields")
def get_breakpoints(runtime: RuntimeDep):
    return runtime.breakpoints()


@router.delete("/breakpoints/{bp_id}", response_model=BreakpointId, summary="Remove a breakpoint")
def delete_breakpoint(bp_id: int, runtime: RuntimeDep):
    runtime.remove_breakpoint(bp_id)
    return {"id": bp_id}
