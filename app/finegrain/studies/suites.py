"""Golden episodes: a named suite of pinned episodes and the outcomes expected of them, checked after an edit.

A suite pins (seed, scenario, difficulty, arbitration, settings) and what the network did there: reached the goal
or not, its collisions, its time and how it ended. ``check`` runs the same episodes on another network and sorts
each into same, better or worse: worse when the goal is no longer reached, when there are more collisions, or
when the time grew beyond the suite's tolerance. Suites are kept in the study database; the shipped networks'
suites ship as files (``networks/suites/NAME.json``) and are found by name when the database has none.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from finegrain.model import Network, error_path
from finegrain.resources import networks_dir
from finegrain.sim.episode import EpisodeSettings

from .runner import execute, settings_data
from .spec import SpecError, StudySpec
from .store import Store
from .versions import canonical_text, version_id

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)
Verdict = Literal["same", "better", "worse"]


class Outcome(BaseModel):
    model_config = _STRICT

    reached_goal: bool
    collisions: int = Field(ge=0)
    time_s: float = Field(ge=0)
    end: str


class PinnedEpisode(BaseModel):
    model_config = _STRICT

    seed: int = Field(ge=0)
    scenario: str
    difficulty: str
    arbitration: Literal["fusion", "priority"] = "fusion"
    settings: dict[str, Any] = {}
    expected: Outcome

    @field_validator("settings")
    @classmethod
    def _settings(cls, v: dict[str, Any]) -> dict[str, Any]:
        return StudySpec.model_validate({"name": "-", "networks": ["-"], "seeds": [0], "settings": v}).settings

    def episode_settings(self) -> EpisodeSettings:
        return replace(EpisodeSettings(**self.settings), scenario=self.scenario, difficulty=self.difficulty,
                       arbitration=self.arbitration)

    @property
    def label(self) -> str:
        return f"{self.scenario}/{self.difficulty}/{self.arbitration} seed {self.seed}"


class Suite(BaseModel):
    """A named set of pinned episodes; ``network`` names the network they were pinned on."""

    model_config = _STRICT

    name: str = Field(min_length=1, max_length=100)
    network: str = Field(description="the network the outcomes were pinned on: a shipped name or a file")
    version: str | None = Field(default=None, description="its version id when pinned")
    time_tolerance_s: float = Field(default=5.0, ge=0)
    time_tolerance_share: float = Field(default=0.2, ge=0)
    episodes: list[PinnedEpisode] = Field(min_length=1)


class SuiteError(ValueError):
    """A suite that cannot be read or found; the message names it and the field."""


def outcome_of(metrics: dict[str, Any]) -> Outcome:
    return Outcome(reached_goal=bool(metrics["reached_goal"]), collisions=int(metrics["collisions"]),
                   time_s=float(metrics["time_s"]), end=str(metrics["end"]))


def verdict(suite: Suite, expected: Outcome, got: Outcome) -> tuple[Verdict, list[str]]:
    """Whether ``got`` is the same as, better or worse than ``expected``, and why."""
    worse: list[str] = []
    better: list[str] = []
    if expected.reached_goal != got.reached_goal:
        (worse if expected.reached_goal else better).append(
            f"{'reached' if expected.reached_goal else expected.end} -> {'reached' if got.reached_goal else got.end}")
    if got.collisions != expected.collisions:
        (worse if got.collisions > expected.collisions else better).append(
            f"collisions {expected.collisions} -> {got.collisions}")
    if expected.reached_goal and got.reached_goal:
        slack = suite.time_tolerance_s + suite.time_tolerance_share * expected.time_s
        if abs(got.time_s - expected.time_s) > slack:
            (worse if got.time_s > expected.time_s else better).append(
                f"time {expected.time_s:.1f} s -> {got.time_s:.1f} s (tolerance {slack:.1f} s)")
    if worse:
        return "worse", worse + better
    return ("better", better) if better else ("same", [])


def _jobs(network: Network, episodes: Sequence[PinnedEpisode]) -> list[tuple[int, tuple]]:
    vid, text = version_id(network), canonical_text(network)
    return [(i, (vid, text, settings_data(ep.episode_settings()), ep.seed)) for i, ep in enumerate(episodes)]


def _run(network: Network, episodes: Sequence[PinnedEpisode], workers: int, backend: str,
         cancel: threading.Event | None, progress: Callable[[int, int], None] | None) -> list[dict[str, Any]]:
    results: list[dict[str, Any] | None] = [None] * len(episodes)

    def finished(i: int, result: dict[str, Any]) -> None:
        results[i] = result
        if progress:
            progress(sum(r is not None for r in results), len(results))
    execute(_jobs(network, episodes), finished, workers, backend, cancel)
    if any(r is None for r in results):
        raise SuiteError("the suite's run was cancelled before every episode ran")
    return [r for r in results if r is not None]


def pin(name: str, network: Network, network_name: str, seeds: Sequence[int], scenarios: Sequence[str],
        difficulties: Sequence[str], arbitrations: Sequence[str] = ("fusion",),
        settings: dict[str, Any] | None = None, workers: int = 1, backend: str = "process") -> Suite:
    """A suite of every combination, with the outcomes ``network`` has there now."""
    settings = settings or {}
    drafts = [dict(seed=s, scenario=sc, difficulty=d, arbitration=a, settings=settings)
              for sc in scenarios for d in difficulties for a in arbitrations for s in seeds]
    placeholder = Outcome(reached_goal=False, collisions=0, time_s=0.0, end="running")
    episodes = [PinnedEpisode(**d, expected=placeholder) for d in drafts]
    results = _run(network, episodes, workers, backend, None, None)
    for r in results:
        if r["error"]:
            raise SuiteError(f"suite {name!r}: an episode failed: {r['error']}")
    pinned = [ep.model_copy(update={"expected": outcome_of(r["metrics"])}) for ep, r in zip(episodes, results,
                                                                                          strict=True)]
    return Suite(name=name, network=network_name, version=version_id(network), episodes=pinned)


def check(suite: Suite, network: Network, workers: int = 1, backend: str = "process",
          cancel: threading.Event | None = None,
          progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Each pinned episode run on ``network``: ``{"episode", "label", "expected", "got", "verdict", "why"}``."""
    out = []
    for i, (ep, r) in enumerate(zip(suite.episodes, _run(network, suite.episodes, workers, backend, cancel,
                                                         progress), strict=True)):
        if r["error"]:
            out.append({"episode": i, "label": ep.label, "expected": ep.expected.model_dump(), "got": None,
                        "verdict": "worse", "why": [f"the episode failed: {r['error']}"]})
            continue
        got = outcome_of(r["metrics"])
        v, why = verdict(suite, ep.expected, got)
        out.append({"episode": i, "label": ep.label, "expected": ep.expected.model_dump(),
                    "got": got.model_dump(), "verdict": v, "why": why})
    return out


def validate_suite(data: Any, source: str | None = None) -> Suite:
    try:
        return Suite.model_validate(data)
    except ValidationError as exc:
        raise SpecError([(error_path(e["loc"]), e["msg"].removeprefix("Value error, ")) for e in exc.errors()],
                        source) from None


def suite_text(suite: Suite) -> str:
    return json.dumps(suite.model_dump(mode="json"), indent=2) + "\n"


def shipped_suites_dir() -> Path:
    return networks_dir() / "suites"


def read_suite_file(path: Path) -> Suite:
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise SuiteError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise SuiteError(f"{path}: not valid JSON: {exc}") from None
    return validate_suite(data, str(path))


def save(store: Store, suite: Suite) -> None:
    store.put_suite(suite.name, suite.model_dump(mode="json"))


def load(store: Store | None, name: str) -> Suite:
    """The suite ``name`` of the database, else the shipped suite of that name; ``SuiteError`` names both."""
    data = store.suite_data(name) if store is not None else None
    if data is not None:
        return validate_suite(data, f"{store.path if store else ''}: suite {name!r}")
    path = shipped_suites_dir() / f"{name}.json"
    if path.is_file():
        return read_suite_file(path)
    known = sorted({*(store.suite_names() if store else []), *(p.stem for p in shipped_suites_dir().glob("*.json"))})
    raise SuiteError(f"no suite {name!r} (known: {', '.join(known) or 'none'})")
