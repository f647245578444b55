"""A/B: two networks on one seed in lock-step (``POST /api/compare``, the JSON of ``finegrain compare --json``),
and the live A/B in the runtime (``/api/ab``: B beside the running network, drawn as a ghost in the UI).

A network is named as the CLI names one: ``running`` (the network running now), a file (``*.json``) under the
server's networks folder or among the shipped networks, or a version of the study database (id, first digits or
name) when the server has one (``app.state.study_store``).
"""

from __future__ import annotations

from typing import Any, Literal

from fastapi import APIRouter, Request
from pydantic import BaseModel, ConfigDict, Field
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException

from finegrain.model import Network, NetworkStore, StoreError, load_network
from finegrain.resources import networks_dir
from finegrain.runtime import Runtime
from finegrain.runtime.pair import WorldError, compare_on
from finegrain.studies.compare import level_off

from ..deps import RuntimeDep
from .models import Explanation

router = APIRouter(prefix="/api", tags=["compare"])
RUNNING = "running"
Arbitration = Literal["fusion", "priority"]


class CompareBody(BaseModel):
    """The fields of ``finegrain compare``."""

    model_config = ConfigDict(extra="forbid")
    a: str = Field(default=RUNNING, min_length=1, max_length=300,
                   description="network A: `running`, a file (*.json) or a version id")
    b: str = Field(default=RUNNING, min_length=1, max_length=300, description="network B, the same way")
    seed: int = Field(ge=0, le=2**31 - 1)
    scenario: str = "random"
    difficulty: str = "default"
    arbitration: Arbitration = Field(default="fusion", description="A's arbitration (and B's, unless b_arbitration)")
    b_arbitration: Arbitration | None = None
    level_off: int | None = Field(default=None, ge=1, description="B with every behavior of this level disabled")
    max_time: float = Field(default=300.0, gt=0, le=3600, description="seconds of simulated time")


class Difference(BaseModel):
    tick: int
    time_s: float
    recorded_tick: int | None = Field(default=None, description="(live A/B) the tick whose commands differ")


class CompareReport(BaseModel):
    """Where A and B first part and why (``studies.compare.compare``)."""

    seed: int
    scenario: str
    difficulty: str
    arbitration_a: str
    arbitration_b: str
    first_command_difference: Difference | None
    first_pose_difference: Difference | None
    flipped_by: str | None = Field(description="the behavior whose change of votes flipped the winner")
    flipped_share: float | None
    decision_a: Explanation | None
    decision_b: Explanation | None
    a: dict[str, Any] = Field(description="A's episode metrics")
    b: dict[str, Any] = Field(description="B's episode metrics")
    diff: dict[str, Any] = Field(description="the structural diff from A to B (versions.diff)")
    carried_signal: list[str]
    silent: list[str]


class AbBody(BaseModel):
    """A live A/B: a new episode of ``seed`` with B beside the running network."""

    model_config = ConfigDict(extra="forbid")
    b: str = Field(default=RUNNING, min_length=1, max_length=300, description="`running`, a file or a version id")
    b_arbitration: Arbitration | None = None
    level_off: int | None = Field(default=None, ge=1)
    seed: int | None = Field(default=None, ge=0, le=2**31 - 1, description="default: the episode's seed")


class AbState(BaseModel):
    """The live A/B: what B is, and where A and B part so far."""

    label: str
    kind: str
    level_off: int | None
    serial: int
    b_network: str | None
    b_last_tick: int
    from_tick: int
    first_command_difference: Difference | None
    first_pose_difference: Difference | None
    flipped_by: str | None
    flipped_share: float | None
    decision_a: Explanation | None
    decision_b: Explanation | None
    diff: dict[str, Any]
    carried_signal: list[str]
    silent: list[str]


class AbClosed(BaseModel):
    open: bool


def network_of(request: Request, runtime: Runtime, ref: str, field: str) -> Network:
    """The network ``ref`` names (``StoreError`` with ``field`` when it names none)."""
    if ref == RUNNING:
        return runtime.network()[0]
    if ref.endswith(".json"):
        for root in ([runtime.store] if runtime.store is not None else []) + [NetworkStore(networks_dir())]:
            try:
                path = root.resolve(ref)
            except StoreError as exc:  # a path out of the folder
                raise StoreError(str(exc), path=field) from None
            if path.is_file():
                return load_network(path)
        raise StoreError(f"{ref!r}: no such file in the networks folder or among the shipped networks", path=field)
    store = getattr(request.app.state, "study_store", None)
    if store is None:
        raise StoreError(f"{ref!r} is neither `running` nor a file (*.json), and this server has no study database "
                         "for version ids", path=field)
    try:
        return store.network(ref)
    except Exception as exc:  # noqa: BLE001  the store's own error names the version
        raise StoreError(f"{ref!r}: {exc}", path=field) from None


def _b(net: Network, level: int | None) -> Network:
    if level is None:
        return net
    try:
        return level_off(net, level)
    except ValueError as exc:
        raise StoreError(str(exc), path="level_off") from None


@router.post("/compare", response_model=CompareReport, response_model_exclude_unset=True,
             summary="Two networks on one seed in lock-step: where they first part and why (finegrain compare)")
async def post_compare(body: CompareBody, request: Request, runtime: RuntimeDep):
    a = network_of(request, runtime, body.a, "a")
    b = _b(network_of(request, runtime, body.b, "b"), body.level_off)
    try:
        return await run_in_threadpool(compare_on, a, b, body.seed, body.scenario, body.difficulty,
                                       body.arbitration, body.b_arbitration, body.max_time)
    except WorldError as exc:
        raise StoreError(str(exc), path=exc.path) from None


@router.post("/ab", response_model=AbState, response_model_exclude_unset=True,
             summary="Start a live A/B: a new episode with B in lock-step beside the running network")
async def post_ab(body: AbBody, request: Request, runtime: RuntimeDep):
    b = None if body.b == RUNNING else network_of(request, runtime, body.b, "b")
    if body.level_off is not None:  # checked here, so that its error names the field
        _b(b or runtime.network()[0], body.level_off)
    return await run_in_threadpool(runtime.open_ab, b, body.b_arbitration, body.level_off, body.seed)


class BranchOut(BaseModel):
    name: str
    fork_tick: int
    last_tick: int


class BranchAbBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(min_length=1, max_length=100, description="a branch of GET /api/branches")


@router.get("/branches", response_model=list[BranchOut],
            summary="The futures rewinds left in this episode (branches), oldest first")
def get_branches(runtime: RuntimeDep):
    return runtime.branch_list()


@router.post("/ab/branch", response_model=AbState, response_model_exclude_unset=True,
             summary="An A/B of the run now against a branch, from the tick they forked at")
def post_branch_ab(body: BranchAbBody, runtime: RuntimeDep):
    if body.name not in {b["name"] for b in runtime.branch_list()}:
        raise StarletteHTTPException(status_code=404, detail=f"name: no branch {body.name!r}")
    return runtime.open_branch_ab(body.name)


@router.get("/ab", response_model=AbState, response_model_exclude_unset=True,
            summary="The live A/B: what B is and where A and B part so far",
            responses={404: {"description": "no A/B is open"}})
def get_ab(runtime: RuntimeDep):
    state = runtime.ab()
    if state is None:
        raise StarletteHTTPException(status_code=404, detail="no A/B is open (POST /api/ab opens one)")
    return state


@router.delete("/ab", response_model=AbClosed, summary="Close the live A/B (the run goes on with A alone)")
def delete_ab(runtime: RuntimeDep) -> AbClosed:
    runtime.close_ab()
    return AbClosed(open=False)
