"""Edits of the running network: one route per kind of object, a batch route, undo, redo, history.

Every route builds typed edits (``finegrain.runtime.edits``) and hands them to the runtime; nothing else."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from finegrain.model import Group, Link, Unit
from finegrain.runtime.edits import (
    AddBehavior,
    AddGroup,
    AddLink,
    AddUnit,
    BehaviorPatch,
    BehaviorSource,
    DeleteBehavior,
    DeleteGroup,
    DeleteLink,
    DeleteUnit,
    EditBatch,
    GroupPatch,
    LinkPatch,
    PatchBehavior,
    PatchGroup,
    PatchLink,
    PatchUnit,
    UnitPatch,
)

from ..deps import IfMatch, RuntimeDep
from .models import History, Revision

router = APIRouter(prefix="/api", tags=["edits"])


def _given(body: Any) -> dict[str, Any]:
    return body.model_dump(mode="json", exclude_unset=True)


def _apply(runtime: RuntimeDep, edit: Any, expected: int | None) -> Revision:
    return Revision(revision=runtime.apply(edit, expected))


@router.post("/edits", response_model=Revision,
             summary="Apply a list of edits atomically: all or none, one revision, one undo step")
def apply_edits(batch: EditBatch, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    return _apply(runtime, batch.edits, expected)


@router.post("/units", response_model=Revision, summary="Add a unit")
def add_unit(unit: Unit, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    return _apply(runtime, AddUnit(unit=unit), expected)


@router.patch("/units/{unit_id}", response_model=Revision, summary="Change a unit (null removes a field)")
def patch_unit(unit_id: str, fields: UnitPatch, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    edit = PatchUnit.model_validate({**_given(fields), "unit": unit_id})
    return _apply(runtime, edit, expected)


@router.delete("/units/{unit_id}", response_model=Revision, summary="Remove a unit and its links")
def delete_unit(unit_id: str, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    return _apply(runtime, DeleteUnit(id=unit_id), expected)


@router.post("/links", response_model=Revision, summary="Add a link")
def add_link(link: Link, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    return _apply(runtime, AddLink(link=link), expected)


@router.patch("/links/{source}/{target}", response_model=Revision, summary="Change a link")
def patch_link(source: str, target: str, fields: LinkPatch, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    edit = PatchLink.model_validate({**_given(fields), "source": source, "target": target})
    return _apply(runtime, edit, expected)


@router.delete("/links/{source}/{target}", response_model=Revision, summary="Remove a link")
def delete_link(source: str, target: str, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    return _apply(runtime, DeleteLink(source=source, target=target), expected)


@router.post("/groups", response_model=Revision, summary="Add a group")
def add_group(group: Group, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    return _apply(runtime, AddGroup(group=group), expected)


@router.patch("/groups/{group_id}", response_model=Revision, summary="Change a group")
def patch_group(group_id: str, fields: GroupPatch, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    edit = PatchGroup.model_validate({**_given(fields), "group": group_id})
    return _apply(runtime, edit, expected)


@router.delete("/groups/{group_id}", response_model=Revision, summary="Remove a group that has no units")
def delete_group(group_id: str, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    return _apply(runtime, DeleteGroup(id=group_id), expected)


@router.post("/behaviors", response_model=Revision,
             summary='Add a behavior: {"template": "pursue_goal", "params": {...}} or {"fragment": {"behaviors", '
                     '"groups", "units", "links"}} to merge in')
def add_behavior(source: BehaviorSource, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    return _apply(runtime, AddBehavior.model_validate(_given(source)), expected)


@router.patch("/behaviors/{behavior_id}", response_model=Revision,
              summary='Change a behavior, e.g. {"enabled": false} to switch it off')
def patch_behavior(behavior_id: str, fields: BehaviorPatch, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    edit = PatchBehavior.model_validate({**_given(fields), "behavior": behavior_id})
    return _apply(runtime, edit, expected)


@router.delete("/behaviors/{behavior_id}", response_model=Revision, summary="Remove a behavior that has no groups")
def delete_behavior(behavior_id: str, runtime: RuntimeDep, expected: IfMatch) -> Revision:
    return _apply(runtime, DeleteBehavior(id=behavior_id), expected)


@router.post("/undo", response_model=Revision, summary="Undo the last change")
def undo(runtime: RuntimeDep) -> Revision:
    return Revision(revision=runtime.undo())


@router.post("/redo", response_model=Revision, summary="Redo the last undone change")
def redo(runtime: RuntimeDep) -> Revision:
    return Revision(revision=runtime.redo())


@router.get("/history", response_model=History, summary="The undo log, newest first, each change in one line")
def history(runtime: RuntimeDep, last: int | None = None) -> History:
    return History.model_validate(runtime.history(last))
