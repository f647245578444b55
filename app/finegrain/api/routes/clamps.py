"""Clamps: a unit held at a value (an experiment setting, not part of the network file)."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict, Field

from ..deps import RuntimeDep

router = APIRouter(prefix="/api", tags=["clamps"])


class ClampBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    value: float = Field(ge=-1.0, le=1.0, description="the activation and output the unit is held at")


class Clamps(BaseModel):
    clamps: dict[str, float] = Field(description="every clamped unit by id, with its value")


@router.put("/units/{unit_id}/clamp", response_model=Clamps,
            summary="Hold a unit (input or compute) at a value until released; survives edits and resets")
def put_clamp(unit_id: str, body: ClampBody, runtime: RuntimeDep):
    runtime.clamp(unit_id, body.value)
    return {"clamps": runtime.snapshot().clamps}


@router.delete("/units/{unit_id}/clamp", response_model=Clamps,
               summary="Release a clamped unit (an input takes up its stream again)")
def delete_clamp(unit_id: str, runtime: RuntimeDep):
    runtime.release(unit_id)
    return {"clamps": runtime.snapshot().clamps}
