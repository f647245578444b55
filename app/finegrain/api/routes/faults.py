"""Faults injected into the vehicle: dead, stuck and noisy rays, lost and delayed VMTs, a biased or weak motor."""

from __future__ import annotations

from fastapi import APIRouter

from finegrain.runtime import Faults

from ..deps import RuntimeDep

router = APIRouter(prefix="/api", tags=["faults"])


@router.get("/sim/faults", response_model=Faults, summary="The faults injected now")
def get_faults(runtime: RuntimeDep):
    return runtime.sim_faults()


@router.put("/sim/faults", response_model=Faults,
            summary="Inject faults from the next tick on (the whole set: a field left out is no fault)")
def put_faults(body: Faults, runtime: RuntimeDep):
    return runtime.set_sim_faults(body)
