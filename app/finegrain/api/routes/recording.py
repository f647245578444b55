"""The recording: what it holds, one recorded tick and its network steps, going back to a tick, export."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Path, Query
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, ConfigDict, Field

from ..deps import RuntimeDep
from .models import SimResult, sim_result

router = APIRouter(prefix="/api", tags=["recording"])

TickPath = Annotated[int, Path(ge=0, description="a recorded control tick (0: the state after the reset)")]
_MEDIA = {"csv": "text/csv", "npz": "application/octet-stream"}


class MarkOut(BaseModel):
    tick: int
    kind: str = Field(description="edit, undo, redo, collision, vmt, end, rewind, fault, clamp, ...")
    text: str


class RecordingInfo(BaseModel):
    """The ticks the recording holds (``last_tick`` -1: none), the control period, its size and its marks."""

    first_tick: int
    last_tick: int
    dt: float = Field(description="seconds of simulated time per tick")
    bytes: int = Field(description="what the recording holds in memory")
    marks: list[MarkOut]


class UnitStateOut(BaseModel):
    activation: float
    output: float
    tags: list[str]


class RecordedTick(BaseModel):
    """One recorded tick: the state after it (unit values are float32, widened)."""

    tick: int
    time_s: float
    revision: int = Field(description="the revision of the network that ran the tick")
    pose: list[float] = Field(description="x (m), y (m), heading (rad)")
    turn_cmd_deg: float = Field(description="the heading to turn to, relative to the vehicle's heading")
    speed_cmd_mps: float
    units: dict[str, UnitStateOut]


class RecordedStep(BaseModel):
    """One network step of a tick (0: the tick's inputs set, before its first step)."""

    step: int
    units: dict[str, UnitStateOut]


class RewindBody(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    tick: int = Field(ge=0, description="go back to the state after this recorded tick")


@router.get("/recording", response_model=RecordingInfo, summary="What the recording holds: ticks, size, marks")
def recording(runtime: RuntimeDep):
    return runtime.recording()


@router.get("/recording/export", response_class=Response, summary="Recorded ticks as CSV or .npz (run --trace)",
            responses={200: {"content": {"text/csv": {}, "application/octet-stream": {}},
                             "description": "one row per tick: tick, time, pose, commands, VMT, unit outputs"}})
def export(runtime: RuntimeDep, format: Literal["csv", "npz"] = "csv",
           first: Annotated[int | None, Query(alias="from", ge=0)] = None,
           last: Annotated[int | None, Query(alias="to", ge=0)] = None):
    data = runtime.export_recording(format, first, last)
    return Response(data, media_type=_MEDIA[format],
                    headers={"Content-Disposition": f'attachment; filename="recording.{format}"'})


# Answered as built (plain floats, lists and strings), not validated again: 5,000 units a step add up.
@router.get("/recording/ticks/{tick}", response_model=RecordedTick, summary="One recorded tick")
def tick(tick: TickPath, runtime: RuntimeDep):
    return JSONResponse(runtime.recorded_tick(tick))


@router.get("/recording/ticks/{tick}/steps", response_model=list[RecordedStep],
            summary="The network steps of a recorded tick, re-derived from the recording")
def steps(tick: TickPath, runtime: RuntimeDep):
    return JSONResponse(runtime.recorded_steps(tick))


@router.post("/sim/rewind", response_model=SimResult,
             summary="Go back to the state after a recorded tick, paused; later ticks are dropped")
def rewind(body: RewindBody, runtime: RuntimeDep):
    runtime.rewind(body.tick)
    return sim_result(runtime.snapshot())
