"""The simulation: the latest snapshot, play, pause, step, reset, run settings; where the UI is."""

from __future__ import annotations

from fastapi import APIRouter, Request

from ..deps import RuntimeDep
from .models import ResetBody, SimResult, SimSettings, SimSettingsResult, State, StepBody, UiUrl, sim_result

router = APIRouter(prefix="/api", tags=["simulation"])


@router.get("/state", response_model=State,
            summary="The latest snapshot: time, units, tags, vehicle, VMT, metrics, revision")
def state(runtime: RuntimeDep):
    return runtime.snapshot().as_dict()


@router.post("/sim/play", response_model=SimResult)
def play(runtime: RuntimeDep):
    runtime.play()
    return sim_result(runtime.snapshot())


@router.post("/sim/pause", response_model=SimResult)
def pause(runtime: RuntimeDep):
    runtime.pause()
    return sim_result(runtime.snapshot())


@router.post("/sim/step", response_model=SimResult, summary="Pause and run control ticks (default 1)")
def step(runtime: RuntimeDep, body: StepBody | None = None):
    runtime.single_step((body or StepBody()).ticks)
    return sim_result(runtime.snapshot())


@router.post("/sim/reset", response_model=SimResult,
             summary="Reset the episode (optionally another seed, scenario, difficulty)")
def reset(runtime: RuntimeDep, body: ResetBody | None = None):
    b = body or ResetBody()
    runtime.reset(b.seed, b.scenario, b.difficulty)
    return sim_result(runtime.snapshot())


@router.put("/sim/settings", response_model=SimSettingsResult,
            summary="Speed factor, arbitration, seed, scenario, difficulty")
def settings(body: SimSettings, runtime: RuntimeDep):
    out = runtime.settings(**body.model_dump(exclude_none=True))
    return {**sim_result(runtime.snapshot()), **out}


@router.get("/ui", response_model=UiUrl, summary="Where the live UI (viser) is served")
def ui(request: Request):
    return {"url": request.app.state.ui_url}
