"""What the routes answer (request bodies are the runtime's edit models and the run models here)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from finegrain.model.constants import SPEED_FACTOR_RANGE


class Revision(BaseModel):
    revision: int


class Imported(Revision):
    """The revision after an import, the network's size and how long the import took."""

    units: int
    links: int
    seconds: float = Field(description="reading (parse and validate) plus installing (compile, engine)")
    read_seconds: float
    install_seconds: float
    message: str = Field(description="e.g. \"loaded 100,000 units, 862,000 links in 1.2 s (read 0.9 s, "
                                     "installed 0.3 s)\"")


class HistoryEntry(BaseModel):
    text: str = Field(description="what the change did, in one line")
    ops: list[str] = Field(description="the ops of its edits")


class History(BaseModel):
    """The undo log, newest first: what undo (and redo) would do next."""

    undo: list[HistoryEntry]
    redo: list[HistoryEntry]
    bytes: int = Field(description="the size of the log's change data")


class SaveBody(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    path: str = Field(min_length=1, max_length=255, description="a .json file name under the networks folder")
    overwrite: bool = Field(default=False, description="replace the file if it exists (else 409, nothing written)")


class Saved(BaseModel):
    path: str
    revision: int


class SimSettings(BaseModel):
    """Run settings; every field is optional. A new seed, scenario or difficulty resets the episode."""

    model_config = ConfigDict(extra="forbid", strict=True)
    speed_factor: float | None = Field(default=None, ge=SPEED_FACTOR_RANGE[0], le=SPEED_FACTOR_RANGE[1])
    arbitration: str | None = None
    seed: int | None = None
    scenario: str | None = None
    difficulty: str | None = None


class ResetBody(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    seed: int | None = None
    scenario: str | None = None
    difficulty: str | None = None


class StepBody(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    ticks: int = Field(default=1, ge=1, le=1000)


class SimResult(BaseModel):
    revision: int
    playing: bool
    time_s: float
    tick: int


class SimSettingsResult(SimResult):
    speed_factor: float
    arbitration: str
    seed: int
    scenario: str
    difficulty: str


def sim_result(snapshot: Any) -> dict[str, Any]:
    return {"revision": snapshot.revision, "playing": snapshot.playing, "time_s": snapshot.time_s,
            "tick": snapshot.tick}


# --- GET /api/state: the latest snapshot (``Snapshot.as_dict``) ------------------------------------------------


class UnitState(BaseModel):
    activation: float
    output: float
    tags: list[str] = Field(description="the tags in flight from the unit")


class Vehicle(BaseModel):
    x: float
    y: float
    heading_rad: float
    vx: float
    vy: float


class Vmt(BaseModel):
    """The latest VMT reading: per heading the distance to the nearest obstacle (blocked: nearer than the range)."""

    headings_deg: list[float]
    distance_m: list[float]
    blocked: list[bool]
    range_m: float
    pose: list[float] = Field(description="where it was taken: x, y, heading (rad)")


class Metrics(BaseModel):
    model_config = ConfigDict(extra="allow")  # the controller's own metrics beside the episode's
    reached_goal: bool
    collisions: int
    time_s: float
    path_length_m: float
    min_clearance_m: float | None
    mean_speed_mps: float
    vmt_count: int
    clipped_inputs: int
    end: str = Field(description="running, goal, time or stuck")
    open_standstill_s: float


class PausedBy(BaseModel):
    id: int
    kind: str
    tick: int
    text: str


class State(BaseModel):
    """The latest snapshot: time, every unit's state, the vehicle, the VMT, metrics, clamps, faults."""

    revision: int
    time_s: float
    tick: int
    step: int = Field(description="network steps since the reset")
    playing: bool
    speed_factor: float
    arbitration: str
    seed: int
    scenario: str
    difficulty: str
    engine_backend: str = Field(description="numpy or compiled")
    units: dict[str, UnitState]
    vehicle: Vehicle
    vmt: Vmt | None
    metrics: Metrics
    chosen_turn_deg: float
    speed_command: float
    drivable: bool
    problems: list[str] = Field(description="what the vehicle needs of the network and it lacks")
    overruns: int
    faults: int = Field(description="control ticks that raised (the run paused)")
    last_fault: str | None
    clamps: dict[str, float]
    sim_faults: dict[str, Any] = Field(description="the injected faults (the Faults model's fields)")
    paused_by: PausedBy | None


# --- GET /api/explain: the decision by its votes (``runtime.explain``) ----------------------------------------


class HeadingVotes(BaseModel):
    unit: str
    heading_deg: float | None
    votes: dict[str, float] = Field(description="per behavior, the sum of its units' contributions")
    total: float
    activation: float
    winner: bool
    updated_step: int
    updated_tick: int
    clamped: bool


class Choice(BaseModel):
    unit: str
    heading_deg: float | None
    total: float


class ChainLink(BaseModel):
    unit: str
    behavior: str
    activation: float
    output: float
    votes: dict[str, float]
    updated_step: int
    updated_tick: int
    driven_by: str | None = None


class SpeedDecision(BaseModel):
    unit: str
    activation: float
    output: float
    votes: dict[str, float]
    total: float
    chain: list[ChainLink] = Field(description="upstream along the contribution that decided each unit")


class Explanation(BaseModel):
    tick: int
    step: int
    arbitration: str
    group: str
    choice_group: str
    behaviors: list[str]
    headings: list[HeadingVotes]
    winner: Choice | None
    runner_up: Choice | None
    margin: float | None
    without: dict[str, float | None] = Field(description="per behavior, the heading that would win without it")
    speed: SpeedDecision | None
    note: str | None = None


class UiUrl(BaseModel):
    url: str | None


# --- versions and studies (routes/versions.py, routes/studies.py) -----------------------------------------------


class Created(BaseModel):
    """What a POST made: its id (a version's full SHA-256, a study's 12 hex digits)."""

    id: str


class VersionOut(BaseModel):
    id: str = Field(description="the SHA-256 of the network's canonical text")
    short: str = Field(description="its first 12 hex digits (accepted wherever an id is)")
    parent: str | None = Field(description="the version it was made from")
    message: str
    created: float = Field(description="Unix time")
    names: list[str]


class NewVersion(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    message: str = Field(max_length=500, description="what this version is")
    name: str | None = Field(default=None, max_length=100, description="a name to call it by")


class VersionName(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    name: str = Field(min_length=1, max_length=100, description="1-100 characters, no slashes")


class ChangedOut(BaseModel):
    id: str
    fields: dict[str, list[Any]] = Field(description="per field: [in a, in b]")


class KindDiffOut(BaseModel):
    added: list[str]
    removed: list[str]
    changed: list[ChangedOut]


class VersionDiff(BaseModel):
    """What turns version a into version b, per kind of object (links named ``source -> target``)."""

    a: str
    b: str
    empty: bool
    network: dict[str, list[Any]] = Field(description="the network's own fields that changed: [in a, in b]")
    behaviors: KindDiffOut
    groups: KindDiffOut
    units: KindDiffOut
    links: KindDiffOut
    lines: list[str] = Field(description="one line a difference")


class StudyListed(BaseModel):
    id: str
    name: str
    status: str
    total: int
    done: int
    created: float


class Cell(BaseModel):
    """One combination of the study's dimensions, summarized over its seeds (``stats.summarize_cell``)."""

    model_config = ConfigDict(extra="allow")
    network: str
    version: str
    arbitration: str
    scenario: str
    difficulty: str
    episodes: int
    reached: int
    success_rate: float | None
    success_low: float | None = Field(description="95 % Wilson interval")
    success_high: float | None
    ends: dict[str, int]


class Paired(BaseModel):
    """Two cells that differ in the network alone or in the arbitration alone, on their common seeds."""

    model_config = ConfigDict(extra="allow")
    differs_in: str
    seeds: int
    a_won: int
    b_won: int
    p_value: float = Field(description="exact two-sided sign test")


class StudyOut(BaseModel):
    id: str
    name: str
    status: str = Field(description="queued, running, done, cancelled or failed")
    done: int
    total: int
    error: str | None
    cells: list[Cell]
    paired: list[Paired]
    running_here: bool = Field(description="its thread runs in this server now")


class StudyRow(BaseModel):
    """One episode of a study: the contract's fields, and all that replays it (settings, every metric)."""

    row: int
    network: str
    version: str
    arbitration: str
    scenario: str
    difficulty: str
    seed: int
    reached_goal: bool | None
    collisions: int | None
    time_s: float | None
    path_length_m: float | None
    end: str | None = Field(description="goal, time or stuck")
    stuck_reason: str | None = Field(description="standstill or no_progress")
    longest_standstill_s: float | None
    failure_tick: int | None = Field(description="where its failure began (None: a clean success)")
    faults: str
    error: str
    settings: dict[str, Any] | None
    package_version: str | None
    metrics: dict[str, Any]


class Cancelled(BaseModel):
    id: str
    cancelled: bool = Field(description="False when the study was not running in this server")


class Replayed(BaseModel):
    """The row's episode, loaded into the live runtime and paused at ``tick``."""

    study: str
    row: int
    version: str
    seed: int
    tick: int = Field(description="the tick reached: the failure's (a reached episode: 0)")
    failure_tick: int | None
    revision: int
