"""A study's spec: networks x arbitrations x scenarios x difficulties x faults x seeds, and the episode settings.

The same pydantic model reads a TOML or JSON file, a REST body and the UI's form; it is strict as the network
format is (unknown fields, strings for numbers, NaN are errors, each naming its field).
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any, Literal, get_type_hints

from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, create_model, field_validator

from finegrain.model import error_path
from finegrain.sim.episode import EpisodeSettings
from finegrain.sim.faults import Faults
from finegrain.sim.scenarios import SCENARIOS
from finegrain.sim.terrain import DIFFICULTIES

MAX_SEEDS = 1_000_000
# Fields of EpisodeSettings a spec's ``settings`` may set: the others are the study's own dimensions.
DIMENSIONS = ("scenario", "difficulty", "arbitration", "faults")
SETTINGS_FIELDS = tuple(f.name for f in fields(EpisodeSettings) if f.name not in DIMENSIONS)


class SpecError(ValueError):
    """A spec that cannot run; ``problems`` are (field path, message) pairs, as the network's errors."""

    def __init__(self, problems: list[tuple[str, str]], source: str | None = None):
        self.problems, self.source = problems, source
        where = f"{source}: " if source else ""
        super().__init__(where + "; ".join(f"{p}: {m}" if p else m for p, m in problems))


def parse_seeds(text: str) -> list[int]:
    """``"0-39"``, ``"1,5,9"`` or ``"0-9,20-29"`` as a list of seeds, in order, each once."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        lo, sep, hi = part.partition("-") if not part.startswith("-") else (part, "", "")
        try:
            first, last = (int(lo), int(hi)) if sep else (int(part), int(part))
        except ValueError:
            raise ValueError(f"{text!r} is not a list of seeds such as 0-39 or 1,5,9") from None
        if first < 0 or last < 0:
            raise ValueError(f"{part!r}: seeds are 0 or more")
        if last < first:
            raise ValueError(f"{part!r}: an empty range (the last seed is before the first)")
        if last - first + 1 + len(seeds) > MAX_SEEDS:
            raise ValueError(f"{text!r}: more than {MAX_SEEDS:,} seeds")
        seeds += range(first, last + 1)
    return list(dict.fromkeys(seeds))


class StudySpec(BaseModel):
    """What a study runs: every combination of the lists, on every seed."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)

    name: str = Field(min_length=1, max_length=200, description="what the study is for")
    networks: list[str] = Field(min_length=1, max_length=50,
                                description="network files, or version ids (or their names) of the database")
    arbitrations: list[Literal["fusion", "priority"]] = Field(default=["fusion"], min_length=1)
    scenarios: list[str] = Field(default=["random"], min_length=1, description=f"of {', '.join(SCENARIOS)}")
    difficulties: list[str] = Field(default=["default"], min_length=1, description=f"of {', '.join(DIFFICULTIES)}")
    seeds: str | list[int] = Field(description='"0-39", "1,5,9" or a list of seeds')
    faults: list[Faults] | None = Field(default=None, description="fault sets, each a dimension value; none: none")
    settings: dict[str, Any] = Field(default={}, description=f"EpisodeSettings fields: {', '.join(SETTINGS_FIELDS)}")

    @field_validator("scenarios", "difficulties")
    @classmethod
    def _known(cls, v: list[str], info: ValidationInfo) -> list[str]:
        known, what = (SCENARIOS, "scenario") if info.field_name == "scenarios" else (DIFFICULTIES, "difficulty")
        for name in v:
            if name not in known:
                raise ValueError(f"unknown {what} {name!r} (choose from {', '.join(known)})")
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v: str | list[int]) -> str | list[int]:
        seeds = parse_seeds(v) if isinstance(v, str) else v
        if not seeds:
            raise ValueError("no seed given")
        if any(s < 0 for s in seeds):
            raise ValueError("seeds are 0 or more")
        if len(set(seeds)) != len(seeds):
            raise ValueError("a seed is listed twice")
        return v

    @field_validator("settings")
    @classmethod
    def _settings(cls, v: dict[str, Any]) -> dict[str, Any]:
        for k in v:
            if k in DIMENSIONS:
                raise ValueError(f"{k!r} is a dimension of the study: give it as {k}s" if k != "faults" else
                                 "'faults' is a dimension of the study: give it at the top level")
            if k not in SETTINGS_FIELDS:
                raise ValueError(f"unknown setting {k!r} (EpisodeSettings has {', '.join(SETTINGS_FIELDS)})")
        try:
            _SETTINGS.model_validate(v)
        except ValidationError as exc:
            err = exc.errors()[0]
            raise ValueError(f"{error_path(err['loc'])}: {err['msg']}") from None
        return v

    def seed_list(self) -> list[int]:
        return parse_seeds(self.seeds) if isinstance(self.seeds, str) else list(self.seeds)

    def fault_list(self) -> list[Faults | None]:
        return list(self.faults) if self.faults else [None]

    def episode_settings(self) -> EpisodeSettings:
        """The settings every episode shares (its dimensions are set per cell)."""
        return EpisodeSettings(**self.settings)


# EpisodeSettings' own fields and types, as a strict model (a dataclass is only checked as an instance).
_FIELDS: dict[str, Any] = {f.name: (get_type_hints(EpisodeSettings)[f.name], f.default)
                           for f in fields(EpisodeSettings) if f.name in SETTINGS_FIELDS}
_SETTINGS = create_model("EpisodeSettingsFields", __config__=ConfigDict(extra="forbid", strict=True,
                                                                         allow_inf_nan=False), **_FIELDS)


def validate_spec(data: Any, source: str | None = None) -> StudySpec:
    """A ``StudySpec`` from plain data; ``SpecError`` names each wrong field."""
    try:
        spec = StudySpec.model_validate(data)
    except ValidationError as exc:
        raise SpecError([(error_path(e["loc"]), e["msg"].removeprefix("Value error, ")) for e in exc.errors()],
                        source) from None
    return spec


def read_spec_file(path: str | Path) -> Any:
    """The data of a ``.toml`` or ``.json`` spec file; ``SpecError`` names the file when it cannot be read."""
    path = Path(path)
    toml = path.suffix.lower() == ".toml"
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SpecError([("", f"cannot read: {exc.strerror or exc}")], str(path)) from None
    try:
        return tomllib.loads(raw.decode()) if toml else json.loads(raw, parse_constant=_no_constant)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError, ValueError) as exc:
        raise SpecError([("", f"not valid {'TOML' if toml else 'JSON'}: {exc}")], str(path)) from None


def load_spec(path: str | Path) -> StudySpec:
    """The study spec in a ``.toml`` or ``.json`` file; errors name the file and the field."""
    return validate_spec(read_spec_file(path), str(path))


def _no_constant(name: str) -> None:
    raise ValueError(f"{name} is not a number")
