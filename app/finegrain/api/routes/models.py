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
