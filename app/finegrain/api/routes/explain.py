"""Why the vehicle chose what it chose: the votes into TURN CHOICES by behavior, and what drove SPEED."""

from __future__ import annotations

from fastapi import APIRouter, Query
from starlette.exceptions import HTTPException as StarletteHTTPException

from ..deps import RuntimeDep
from .models import Explanation

router = APIRouter(prefix="/api", tags=["explain"])


@router.get("/explain", response_model=Explanation, response_model_exclude_unset=True,
            summary="The decision at a tick (default now): per heading the votes by behavior, the winner, the "
                    "runner-up, the margin, the heading without each behavior, the speed")
def get_explain(runtime: RuntimeDep, tick: int | None = Query(default=None, ge=0,
                                                               description="a recorded tick (default: now)")
                ):
    try:
        return runtime.explain(tick)
    except LookupError as exc:
        raise StarletteHTTPException(status_code=404, detail=str(exc)) from None
