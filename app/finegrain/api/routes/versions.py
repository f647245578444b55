"""Versions of the network in the server's database: store the running one, list, check out, name, diff."""

from __future__ import annotations

from fastapi import APIRouter

from ..deps import StudiesDep
from .models import Created, NewVersion, Revision, VersionDiff, VersionName, VersionOut

router = APIRouter(prefix="/api", tags=["versions"])


@router.post("/versions", response_model=Created, status_code=201,
             summary="Store the running network as a version (the same network is the same version)")
def post_version(body: NewVersion, studies: StudiesDep):
    return {"id": studies.add_version(body.message, body.name)["id"]}


@router.get("/versions", response_model=list[VersionOut], summary="Every version, newest first")
def get_versions(studies: StudiesDep):
    return studies.versions()


@router.get("/versions/{ref}", response_model=VersionOut,
            summary="One version, by its id, a unique prefix of 4 hex digits or more, or a name")
def get_version(ref: str, studies: StudiesDep):
    return studies.version(ref)


@router.post("/versions/{ref}/checkout", response_model=Revision,
             summary="Run this version from now on (one undoable change of the running network)")
def checkout_version(ref: str, studies: StudiesDep):
    return {"revision": studies.checkout(ref)}


@router.put("/versions/{ref}/name", response_model=VersionOut,
            summary="Name the version (a name moves to the version last given it)")
def name_version(ref: str, body: VersionName, studies: StudiesDep):
    return studies.name_version(ref, body.name)


@router.get("/versions/{a}/diff/{b}", response_model=VersionDiff,
            summary="What turns version a into version b: objects added, removed and changed, with their fields")
def diff_versions(a: str, b: str, studies: StudiesDep):
    return studies.diff(a, b)
