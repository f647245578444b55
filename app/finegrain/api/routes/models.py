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
