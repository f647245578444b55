"""Studies: many seeded episodes per version, run beside the live loop; their progress, summary and rows, and a
row replayed in the live runtime (paused where its failure began)."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query

from finegrain.studies.spec import StudySpec

from ..deps import StudiesDep
from .models import Cancelled, Created, Replayed, StudyListed, StudyOut, StudyRow

router = APIRouter(prefix="/api", tags=["studies"])

RowOrder = Literal["row", "network", "version", "arbitration", "scenario", "difficulty", "faults", "seed",
                   "reached_goal", "collisions", "time_s", "path_length_m", "end", "stuck_reason",
                   "longest_standstill_s", "failure_tick", "error"]
PAGE_MAX = 10_000


@router.post("/studies", response_model=Created, status_code=201,
             summary="Start a study (its networks: version ids or names); resumes the same spec's study")
def post_study(body: StudySpec, studies: StudiesDep):
    return {"id": studies.start(body)}


@router.get("/studies", response_model=list[StudyListed], summary="Every study, newest first")
def get_studies(studies: StudiesDep):
    return studies.studies()


@router.get("/studies/{study_id}", response_model=StudyOut,
            summary="A study's progress and summary: per cell success with its interval, paired sign tests")
def get_study(study_id: str, studies: StudiesDep):
    return studies.status(study_id)


@router.get("/studies/{study_id}/rows", response_model=list[StudyRow],
            summary="A study's rows, filtered by end reason, sorted by any column, a page at a time")
def get_rows(study_id: str, studies: StudiesDep, end: str | None = None, order: RowOrder = "row",
             descending: bool = False, offset: Annotated[int, Query(ge=0)] = 0,
             limit: Annotated[int, Query(ge=1, le=PAGE_MAX)] = PAGE_MAX):
    return studies.rows(study_id, end, order, descending, offset, limit)


@router.delete("/studies/{study_id}", response_model=Cancelled,
               summary="Cancel the study after the episodes under way (the rows written stay)")
def cancel_study(study_id: str, studies: StudiesDep):
    full = studies.progress(study_id)["id"]
    return {"id": full, "cancelled": studies.cancel(full)}


@router.post("/studies/{study_id}/rows/{row}/replay", response_model=Replayed,
             summary="Load the row's episode (version, settings, seed) into the live runtime, paused where its "
                     "failure began (a reached episode: at its start)")
def replay_row(study_id: str, row: int, studies: StudiesDep):
    return studies.replay(study_id, row)
